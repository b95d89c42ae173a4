name: stuck_elevator
description: "+10 ft/s velocity step at t = 1 s; the elevator sticks where it is at t = 3 s, the engine loses 40% of its thrust over 4 s from t = 5 s: the throttle alone has to hold the speed"
aircraft: cessna182
plant: analytic
trim: {airspeed_fps: 168.9, altitude_ft: 1000}
duration_s: 20
dt_s: 0.01
commands:
  - {channel: U, time_s: 1.0, size: 10.0}
controllers: [ndi, ndi+abc]
failures:
  - {kind: elevator_stuck, after_s: 3.0}
  - {kind: thrust_ramp, factor: 0.6, duration_s: 4.0, after_s: 5.0}
