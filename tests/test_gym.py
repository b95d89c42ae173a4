"""harness.gym: the Gymnasium environment flies a scenario as ``harness run`` does, passes Gymnasium's own
checker on both plants, is reproducible by its seed, and judges each episode with the harness's criteria."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import harness  # noqa: E402
from harness.gym import ACTION_NAMES, OBSERVATION_NAMES, HarnessEnv  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _noisy_turbulent(duration_s: float = 3.0) -> harness.Scenario:
    """The turbulence scenario (wind, a gust, Dryden turbulence) flown through sensor_noise's sensors."""
    turb, noisy = harness.load_scenario("turbulence"), harness.load_scenario("sensor_noise")
    atmosphere = turb.atmosphere.model_dump(exclude_none=True)
    atmosphere["gusts"] = [dict(g, time_s=1.5, length_s=1.0) for g in atmosphere["gusts"]]
    sensors = [dict(s.model_dump(), after_s=min(s.after_s, 0.5)) for s in noisy.sensors]
    return harness.scenario_with(turb, duration_s=duration_s, sensors=sensors, atmosphere=atmosphere,
                                 commands=[{"channel": "theta", "time_s": 1.0, "size": 1.0}])


def _fly(env: HarnessEnv, actions, seed: int | None) -> tuple[np.ndarray, np.ndarray, dict]:
    obs, _ = env.reset(seed=seed)
    seen, rewards = [obs], []
    for a in actions:
        obs, r, terminated, truncated, info = env.step(a)
        seen.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(seen), np.array(rewards), info


def test_check_env_passes_on_the_analytic_plant():
    from gymnasium.utils.env_checker import check_env

    for kwargs in ({"action": "direct"}, {"action": "residual", "controller": "ndi+abc"}):
        env = HarnessEnv(_noisy_turbulent(), plant="analytic", **kwargs)
        check_env(env, skip_render_check=True)
        assert env.observation_space.shape == (len(OBSERVATION_NAMES),) == (len(env.observation_names),)
        assert env.action_space.shape == (len(ACTION_NAMES),)


@pytest.mark.jsbsim
def test_check_env_passes_on_jsbsim():
    """Measured 1.6-5 s (JSBSim's FDM is built at each reset)."""
    from gymnasium.utils.env_checker import check_env

    env = HarnessEnv("engine_fail", plant="jsbsim", action="residual", controller="ndi")
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.setup.plant_kind == "jsbsim" and info["seed"] == 0
    env.close()


def test_the_same_seed_gives_the_same_episode_in_noise_and_turbulence():
    sc = _noisy_turbulent()
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.05, 0.05, (300, 2)).astype(np.float32)
    env = HarnessEnv(sc, action="residual", controller="ndi")
    obs_a, rew_a, info_a = _fly(env, actions, seed=7)
    obs_b, rew_b, info_b = _fly(HarnessEnv(sc, action="residual", controller="ndi"), actions, seed=7)
    assert info_a["status"] == "ok" and obs_a.shape == (301, len(OBSERVATION_NAMES))
    np.testing.assert_allclose(obs_a, obs_b, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(rew_a, rew_b, rtol=1e-9)
    assert info_a["metrics"].keys() == info_b["metrics"].keys() and info_a["verdict"] == info_b["verdict"]
    # another seed: other noise and turbulence (the sensed U differs by more than its 0.2 ft/s noise, often)
    obs_c, _, _ = _fly(env, actions, seed=8)
    iu = OBSERVATION_NAMES.index("U_fps")
    assert np.mean(np.abs(obs_c[:, iu] - obs_a[:, iu]) > 0.2) > 0.1
    # unseeded resets draw their seeds from the environment's generator: reproducible after a seeded one
    env.reset(seed=11)
    seeds = [env.reset()[1]["seed"] for _ in range(2)]
    env.reset(seed=11)
    assert [env.reset()[1]["seed"] for _ in range(2)] == seeds and seeds[0] != seeds[1]


def test_a_zero_residual_is_the_episode_harness_run_flies():
    """reset(seed=scenario.seed) with a zero residual on the controller: the run harness run flies and judges
    (its compiled loop, here the Python one), the same metrics and verdicts; the default rewards sum to minus
    its tracking cost."""
    sc = harness.scenario_with(_noisy_turbulent(8.0), controllers=["ndi+abc"])
    ref = harness.run_scenario(sc).runs[0]
    env = HarnessEnv(sc, action="residual", controller="ndi+abc")
    obs, rewards, info = _fly(env, np.zeros((10_000, 2), np.float32), seed=sc.seed)
    assert len(rewards) == 800 and info["status"] == ref.status == "ok"
    assert info["verdict"] == ref.verdict and info["verdict_reason"] == ref.verdict_reason
    assert {k: c["passed"] for k, c in info["criteria"].items()} == {k: c["passed"] for k, c in ref.criteria.items()}
    assert info["metrics"].keys() == ref.metrics.keys()
    for name, value in ref.metrics.items():
        assert info["metrics"][name] == pytest.approx(value, rel=1e-6, abs=1e-9, nan_ok=True), name
    assert rewards.sum() == pytest.approx(-ref.info["jperf_tracking"], rel=1e-9)
    run = env.outcome.runs[0]
    assert run.controller == "ndi+abc" and np.all(run.telemetry["residual_elevator_deg"] == 0)
    assert {"margin_elevator_gain_db", "margin_throttle_phase_deg"} <= info["criteria"].keys()
    np.testing.assert_allclose(run.channels["U_sensed_fps"], ref.channels["U_sensed_fps"], rtol=1e-6, atol=1e-6)
    assert set(harness.verdicts(env.outcome)["criterion"]) == {"status", *ref.criteria}


def test_direct_actions_span_the_actuators_and_leaving_the_envelope_terminates():
    sc = harness.load_scenario("engine_fail")
    act = harness.load_aircraft(sc.aircraft).actuators
    env = HarnessEnv(sc)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(np.array([1.0, 1.0], np.float32))  # full down, full power
        steps += 1
    assert terminated and not truncated and info["status"] == "diverged" and info["verdict"] == "fail"
    assert steps < 4000 and "t = " in info["reason"]
    run = env.outcome.runs[0]
    assert run.channels["elevator_cmd_deg"] == pytest.approx(act.elevator_max_deg)
    assert run.channels["thrust_cmd_lbf"] == pytest.approx(act.thrust_max_lbf)
    # the terminating step pays the rest of the episode: far more than any step before it
    assert reward < 100 * min(-1e-6, info["costs"]["jperf_to_t_end"] / -steps)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    env.step(np.array([-1.0, -1.0]))
    env.close()
    assert env._flight is None  # noqa: SLF001 (closed: the plant released)


def test_an_episode_truncates_at_the_scenario_end_with_its_metrics():
    sc = harness.scenario_with(harness.load_scenario("pitch_doublet"), duration_s=1.0, commands=[])
    env = HarnessEnv(sc, reward=lambda tr: 1.0)
    obs, info = env.reset(seed=1)
    trim = env.setup.plant_trim
    assert obs[OBSERVATION_NAMES.index("U_fps")] == pytest.approx(trim.state.U, rel=1e-6)
    assert obs[OBSERVATION_NAMES.index("t_s")] == 0.0
    total = 0.0
    for k in range(100):
        obs, r, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        total += r
        assert not terminated and truncated == (k == 99)
    assert total == 100.0 and obs[OBSERVATION_NAMES.index("t_s")] == pytest.approx(1.0)
    assert info["status"] == "ok" and info["verdict"] in ("pass", "fail", "undetermined")
    assert "max_load_factor_g" in info["metrics"] and "jperf" in info["costs"]
    assert len(env.outcome.runs[0].t) == 101


def test_reset_options_change_the_scenario():
    env = HarnessEnv("engine_fail", action="residual", controller="ndi")
    short = harness.scenario_with(harness.load_scenario("velocity_step"), duration_s=0.5, commands=[])
    env.reset(seed=0, options={"scenario": short})
    steps = 0
    while not env.step(np.zeros(2))[3]:
        steps += 1
    assert steps + 1 == 50 and env.scenario.name == short.name
    with pytest.raises(ValueError, match="unknown 'horizon'"):
        env.reset(options={"horizon": 3})


def test_mistakes_are_refused_in_one_line():
    with pytest.raises(ValueError, match="action 'torque': one of direct, residual"):
        HarnessEnv("engine_fail", action="torque")
    with pytest.raises(ValueError, match="controller: only with action='residual'"):
        HarnessEnv("engine_fail", controller="ndi")
    with pytest.raises(ValueError, match="unknown plant 'xplane'"):
        HarnessEnv("engine_fail", plant="xplane")
    with pytest.raises(ValueError, match="residual_scale"):
        HarnessEnv("engine_fail", action="residual", residual_scale=0)
    with pytest.raises(harness.ScenarioError):
        HarnessEnv("no_such_scenario")
    env = HarnessEnv("engine_fail")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="2 numbers"):
        env.step(np.zeros(3))


@pytest.mark.slow
def test_gymnasium_is_optional():
    """``import harness`` (and flying) never imports gymnasium; harness.gym without it names the extra in one line."""
    code = ("import sys, harness; harness.load_scenario('engine_fail'); harness.Scenario; "
            "assert 'gymnasium' not in sys.modules, 'gymnasium imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    blocked = "import sys; sys.modules['gymnasium'] = None; import harness.gym"
    out = subprocess.run([sys.executable, "-c", blocked], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode != 0
    assert out.stderr.strip().splitlines()[-1] == (
        "ImportError: harness.gym needs gymnasium: pip install 'snac-ndi-harness[gym]'")


def test_the_registered_id_makes_the_environment():
    env = gymnasium.make("harness/Scenario-v0", scenario="engine_fail", action="residual", controller="ndi")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (len(OBSERVATION_NAMES),) and isinstance(env.unwrapped, HarnessEnv)
    env.close()


@pytest.mark.jsbsim
@pytest.mark.slow
def test_a_zero_residual_on_jsbsim_is_the_run_harness_run_flies():
    """On JSBSim too (harness run's compiled JSBSim loop against the environment's Python one; measured 20 s,
    most of it the stability margins' linearisation on JSBSim, which both runs do)."""
    sc = harness.scenario_with(harness.load_scenario("engine_fail"), duration_s=10.0, controllers=["ndi+abc"])
    ref = harness.run_scenario(sc, plant_kind="jsbsim").runs[0]
    env = HarnessEnv(sc, plant="jsbsim", action="residual")
    _, rewards, info = _fly(env, np.zeros((10_000, 2), np.float32), seed=sc.seed)
    assert len(rewards) == 1000 and info["status"] == ref.status == "ok" and info["verdict"] == ref.verdict
    assert {k: c["passed"] for k, c in info["criteria"].items()} == {k: c["passed"] for k, c in ref.criteria.items()}
    for name, value in ref.metrics.items():
        assert info["metrics"][name] == pytest.approx(value, rel=1e-6, abs=1e-9, nan_ok=True), name
    assert rewards.sum() == pytest.approx(-ref.info["jperf_tracking"], rel=1e-9)
