# What a night flies: `harness regress regression/nightly.yaml --baseline regression/baseline ...`
# (harness/studies/regress.py documents the format). Paths are relative to this file.
# After an intended change of behaviour, regenerate the baseline with the one command
#   harness regress regression/nightly.yaml --baseline regression/baseline --update-baseline
# and say why in the commit.
name: nightly
description: every shipped scenario on the analytic plant and on JSBSim, plus small seeded campaigns
plants: [analytic, jsbsim]
decimate: 20                 # baseline traces keep every 20th sample (0.2 s at dt 0.01 s)

tolerances:                  # defaults for every entry; an entry's own tolerances override them key by key
  metrics:                   # |now - baseline| <= abs + rel * |baseline|
    "*": {abs: 1.0e-6, rel: 1.0e-3}
    jperf: {abs: 1.0, rel: 1.0e-3}               # Eq. (42), physical units
    jperf_to_t_end: {abs: 1.0, rel: 1.0e-3}      # a diverged run's cost up to its end
    j_normalised: {abs: 1.0e-4, rel: 1.0e-3}     # Eq. (13)
    final_U_error_fps: {abs: 1.0e-3, rel: 1.0e-3}
    final_theta_error_deg: {abs: 1.0e-4, rel: 1.0e-3}
    t_end_s: {abs: 1.0e-9}                       # a run that ends at another time diverged differently
    "metrics.*": {abs: 1.0e-4, rel: 1.0e-3}      # verdict metrics (RunResult.metrics)
    "criteria.*": {abs: 1.0e-4, rel: 1.0e-3}     # each criterion's value (RunResult.criteria)
  traces:                    # largest |now - baseline| <= abs + rel * (peak-to-peak of the baseline)
    U_fps: {abs: 0.01}
    W_fps: {abs: 0.01}
    Q_dps: {abs: 0.01}
    theta_deg: {abs: 0.005}
    elevator_deg: {abs: 0.01}
    thrust_lbf: {abs: 0.1}

scenarios:
  - scenario: ../scenarios/table3_row1.yaml
  - scenario: ../scenarios/table3_row2.yaml
  - scenario: ../scenarios/table3_row3.yaml
  - scenario: ../scenarios/table3_row4.yaml
  - scenario: ../scenarios/velocity_step.yaml
  - scenario: ../scenarios/pitch_step_bad_gains.yaml
    tolerances:              # NDI's limit cycle (Fig. 7): its phase drifts first, so judge traces on their range
      traces:
        Q_dps: {abs: 0.01, rel: 0.01}
        theta_deg: {abs: 0.005, rel: 0.01}
        elevator_deg: {abs: 0.01, rel: 0.01}
  - scenario: ../scenarios/engine_fail.yaml
  - scenario: ../scenarios/elevator_fail.yaml
  - scenario: ../scenarios/cm_alpha_error.yaml
  # ordinary flight beyond the paper's cases, and the failure/sensor/atmosphere layer's examples
  - scenario: ../scenarios/pitch_doublet.yaml
  - scenario: ../scenarios/velocity_doublet.yaml
  - scenario: ../scenarios/offset_regulation.yaml
  - scenario: ../scenarios/sensor_noise.yaml
  - scenario: ../scenarios/stuck_elevator.yaml
  - scenario: ../scenarios/turbulence.yaml

# Seeded campaigns, a dozen samples each, flown through harness.campaign.runner.run_campaign and compared
# per controller (mean and max of every numeric column of the results table, the fraction not ok and
# the fraction failing their verdict). Analytic plant only: the compiled core flies them in seconds.
campaigns:
  - campaign: campaigns/nominal_small.yaml
    plants: [analytic]
  - campaign: campaigns/thrust_scale_small.yaml
    plants: [analytic]
  - campaign: campaigns/elevator_scale_small.yaml
    plants: [analytic]
  - campaign: campaigns/cm_alpha_estimate_small.yaml
    plants: [analytic]
