"""The Python binding of plume_sim's tracking environment (nodes/sim/python): the native module and
the gymnasium wrapper. scripts/setup.sh builds it into .venv."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import gymnasium

try:
    import plumetrack_sim
except ImportError as e:  # fail, not skip: scripts/setup.sh always builds it
    raise ImportError(f"plumetrack_sim is not installed in this Python ({e}); run scripts/setup.sh") from e

from plumetrack_sim import ACTION_NAMES, PlumeTrackEnv, TrackingEnv, reward  # noqa: E402

NONE, UP, HARD_LEFT, LEFT, RIGHT, HARD_RIGHT, DOWN = range(7)
SMALL = dict(obs_size=32, scenarios=["S"], randomise=False)
INFO_KEYS = {
    "eh", "ev", "cx", "cy", "area_px", "segment_valid", "smoke_visible", "lost_s", "inside_plume", "outside_s",
    "time_s", "position", "scenario", "end",
}


def test_action_names_follow_controller_action_numbering():
    assert ACTION_NAMES == ("none", "up", "hard_left", "left", "right", "hard_right", "down")
    assert plumetrack_sim.N_ACTIONS == 7
    assert set(plumetrack_sim.SCENARIOS) == {"S", "UL", "UH", "U3D"}


def test_reset_shape_and_dtype():
    env = PlumeTrackEnv(obs_size=32, frame_stack=3, scenarios=["S"])
    assert env.observation_space.shape == (3, 32, 32)
    assert env.observation_space.dtype == np.uint8
    assert env.action_space == gymnasium.spaces.Discrete(7)
    obs, info = env.reset(seed=4)
    assert isinstance(obs, np.ndarray) and obs.shape == (3, 32, 32) and obs.dtype == np.uint8
    assert obs.flags.writeable and obs.flags.c_contiguous
    assert set(np.unique(obs)) <= {0, 255}
    assert obs.any(), "the start is on the plume's centre line: smoke in view"
    assert set(info) == INFO_KEYS
    assert info["end"] == "running" and info["lost_s"] == 0.0 and info["scenario"] == "S"
    native = TrackingEnv(seed=1, obs_size=16, frame_stack=2)
    assert native.observation_shape == (2, 16, 16)
    assert len(native.reset(seed=1)) == native.observation_len == 2 * 16 * 16


def test_step_returns_the_five_tuple():
    env = PlumeTrackEnv(**SMALL)
    env.reset(seed=0)
    out = env.step(NONE)
    assert len(out) == 5
    obs, r, terminated, truncated, info = out
    assert obs.shape == (1, 32, 32) and obs.dtype == np.uint8
    assert type(r) is float and type(terminated) is bool and type(truncated) is bool
    assert set(info) == INFO_KEYS
    assert isinstance(info["position"], tuple) and len(info["position"]) == 3
    assert isinstance(info["area_px"], int) and isinstance(info["smoke_visible"], bool)
    assert info["eh"] == pytest.approx(info["cx"] - 0.5) and info["ev"] == pytest.approx(0.5 - info["cy"])
    assert info["time_s"] == pytest.approx(0.1)
    assert r in (-1.0, 0.0, 0.5, 1.0)
    # numpy integer actions are accepted (action_space.sample() gives them)
    env.step(np.int64(LEFT))
    native = TrackingEnv(**SMALL)
    b, r, terminated, truncated, info = native.step(0)
    assert isinstance(b, bytes) and len(b) == 32 * 32


def test_params_and_options():
    env = TrackingEnv(obs_size=24, dt_s=0.2, max_episode_s=30, scenarios=("UL",), randomise=np.bool_(False), lateral_mps=np.float32(1.0))
    p = env.params
    assert (p["obs_size"], p["dt_s"], p["max_episode_s"], p["scenarios"], p["randomise"]) == (24, 0.2, 30.0, ["UL"], False)
    assert p["lateral_mps"] == 1.0
    assert env.scenario == "UL"
    defaults = plumetrack_sim.default_params()
    assert set(defaults) == set(plumetrack_sim.OPTION_NAMES)
    assert defaults["frame_stack"] == p["frame_stack"]
    assert PlumeTrackEnv(dt_s=0.2, **{k: v for k, v in SMALL.items()}).metadata["render_fps"] == 5


def test_same_seed_same_episode():
    def run(env, seed):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(11)
        frames, rewards, infos = [obs], [], []
        for a in rng.integers(0, 7, size=50):
            obs, r, terminated, truncated, info = env.step(a)
            frames.append(obs)
            rewards.append(r)
            infos.append(info)
            if terminated or truncated:
                break
        return np.stack(frames), rewards, infos

    opts = dict(obs_size=32, frame_stack=2)  # randomised starts, all scenarios
    a = run(PlumeTrackEnv(seed=5, **opts), 21)
    b = run(PlumeTrackEnv(seed=99, **opts), 21)
    assert np.array_equal(a[0], b[0])
    assert a[1] == b[1]
    assert a[2] == b[2]
    env = PlumeTrackEnv(**opts)
    c = run(env, 21)
    d = run(env, 21)  # the same env, reset with the same seed
    assert np.array_equal(a[0], c[0]) and np.array_equal(c[0], d[0]) and a[1] == c[1] == d[1]
    e = run(env, 22)
    assert e[2][0]["position"] != a[2][0]["position"], "another seed, another randomised start"


# (eh, ev, action, reward): DESIGN §3's table, one case per region, and the boundaries as env.rs
# documents them: |eh| < 0.25 centre (±0.25 outer), |ev| <= 0.15 level, |eh| < 0.02 centre band.
REWARDS = [
    # centre, level, centre band: "none"
    (0.0, 0.0, NONE, 1.0),
    (0.01, -0.1, NONE, 1.0),
    (0.01, 0.1, LEFT, -1.0),
    (0.0, 0.0, UP, -1.0),
    # centre, level, left of the band: left +1, hard left +0.5, else -1
    (-0.1, 0.0, LEFT, 1.0),
    (-0.1, 0.0, HARD_LEFT, 0.5),
    (-0.1, 0.0, RIGHT, -1.0),
    (-0.1, 0.0, NONE, -1.0),
    # right symmetric
    (0.1, 0.05, RIGHT, 1.0),
    (0.1, 0.05, HARD_RIGHT, 0.5),
    (0.1, 0.05, LEFT, -1.0),
    # centre, above / below: only up / down
    (0.1, 0.3, UP, 1.0),
    (0.1, 0.3, RIGHT, -1.0),
    (0.0, 0.3, NONE, -1.0),
    (-0.1, -0.3, DOWN, 1.0),
    (-0.1, -0.3, LEFT, -1.0),
    (-0.1, -0.3, UP, -1.0),
    # outer left: hard left +1, left +0.5, up/down +1 when past its band, else -1
    (-0.4, 0.0, HARD_LEFT, 1.0),
    (-0.4, 0.0, LEFT, 0.5),
    (-0.4, 0.0, UP, -1.0),
    (-0.4, 0.0, NONE, -1.0),
    (-0.4, 0.3, UP, 1.0),
    (-0.4, 0.3, HARD_LEFT, 1.0),
    (-0.4, 0.3, DOWN, -1.0),
    (-0.4, -0.3, DOWN, 1.0),
    # outer right symmetric
    (0.4, 0.0, HARD_RIGHT, 1.0),
    (0.4, 0.0, RIGHT, 0.5),
    (0.4, 0.0, DOWN, -1.0),
    (0.4, -0.3, DOWN, 1.0),
    (0.4, -0.3, HARD_RIGHT, 1.0),
    (0.4, -0.3, LEFT, -1.0),
    # boundaries
    (0.25, 0.0, HARD_RIGHT, 1.0),  # eh = 0.25 is outer
    (0.25, 0.0, RIGHT, 0.5),
    (-0.25, 0.0, HARD_LEFT, 1.0),  # eh = -0.25 is outer
    (0.2499, 0.0, RIGHT, 1.0),  # just inside is the inner region
    (0.0, 0.15, NONE, 1.0),  # ev = 0.15 is level
    (0.0, 0.15, UP, -1.0),
    (0.0, -0.15, NONE, 1.0),  # ev = -0.15 is level
    (0.0, 0.1501, UP, 1.0),
    (0.02, 0.0, RIGHT, 1.0),  # eh = 0.02 is right of the centre band
    (0.02, 0.0, NONE, -1.0),
    (-0.02, 0.0, LEFT, 1.0),
    (0.0199, 0.0, NONE, 1.0),
    (-0.5, -0.5, HARD_LEFT, 1.0),  # the image corner
    (-0.5, -0.5, DOWN, 1.0),
    (0.5, 0.5, UP, 1.0),
]


@pytest.mark.parametrize("eh,ev,action,expect", REWARDS)
def test_reward_table(eh, ev, action, expect):
    assert reward(eh, ev, action) == expect


def test_every_point_has_a_right_answer():
    for eh in np.linspace(-0.5, 0.5, 41):
        for ev in np.linspace(-0.5, 0.5, 41):
            rs = [reward(float(eh), float(ev), a) for a in range(7)]
            assert max(rs) == 1.0, (eh, ev, rs)
            assert set(rs) <= {-1.0, 0.5, 1.0}


def test_action_out_of_range_raises():
    env = PlumeTrackEnv(**SMALL)
    env.reset(seed=0)
    for bad in (7, -1, 100):
        with pytest.raises(ValueError, match=f"action {bad} is not one of 0..=6"):
            env.step(bad)
        with pytest.raises(ValueError, match="is not one of"):
            reward(0.0, 0.0, bad)
    with pytest.raises(TypeError):
        env.step("left")
    env.step(NONE)  # still usable


def test_unknown_option_is_named():
    with pytest.raises(TypeError, match="'frame_stak'"):
        TrackingEnv(frame_stak=2)
    with pytest.raises(TypeError, match="'colour'"):
        PlumeTrackEnv(obs_size=32, colour="red")
    with pytest.raises(ValueError, match="obs_size"):
        TrackingEnv(obs_size="big")
    with pytest.raises(ValueError, match="obs_size must be within"):
        TrackingEnv(obs_size=4)
    with pytest.raises(ValueError, match="unknown scenario 'windy'"):
        TrackingEnv(scenarios=["windy"])
    with pytest.raises(ValueError, match="dt_s"):
        TrackingEnv(dt_s=float("nan"))
    with pytest.raises(ValueError, match="render_mode"):
        PlumeTrackEnv(render_mode="human")


# Every checker warning fails the test, except that a directly made env has no spec.
@pytest.mark.filterwarnings("ignore:.*not having a spec")
@pytest.mark.filterwarnings("error")
def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    check_env(PlumeTrackEnv(obs_size=16, frame_stack=2))
    # Through gymnasium.make, so that it has a spec and the checker also tries the render modes.
    check_env(gymnasium.make("PlumeTrack-v0", **SMALL).unwrapped)
    check_env(gymnasium.make("PlumeTrack-v0", render_mode="rgb_array", **SMALL).unwrapped)
    env = gymnasium.make("PlumeTrack-v0", **SMALL)
    obs, info = env.reset(seed=3)
    assert obs.shape == (1, 32, 32)
    env.step(env.action_space.sample())
    env.close()


def test_render():
    env = PlumeTrackEnv(**SMALL)
    obs, _ = env.reset(seed=0)
    m = env.render()
    assert m.shape == (32, 32) and m.dtype == np.uint8 and np.array_equal(m, obs[-1])
    env = PlumeTrackEnv(render_mode="rgb_array", **SMALL)
    obs, _ = env.reset(seed=0)
    rgb = env.render()
    assert rgb.shape == (32, 32, 3) and rgb.dtype == np.uint8 and np.array_equal(rgb[:, :, 1], obs[-1])


def test_step_from_threads_matches_sequential():
    def episode(seed):
        env = TrackingEnv(seed=seed, obs_size=32)
        out = []
        for i in range(30):
            b, r, term, trunc, info = env.step(i % 7)
            out.append((b, r, info["position"]))
        return out

    seeds = [1, 2, 3, 4]
    with ThreadPoolExecutor(4) as pool:
        threaded = list(pool.map(episode, seeds))
    assert threaded == [episode(s) for s in seeds]


def centroid_action(info):
    """Follow the segment: up/down when it is past the vertical band, else toward it."""
    eh, ev = info["eh"], info["ev"]
    if ev > 0.15:
        return UP
    if ev < -0.15:
        return DOWN
    if eh <= -0.25:
        return HARD_LEFT
    if eh >= 0.25:
        return HARD_RIGHT
    if eh <= -0.02:
        return LEFT
    if eh >= 0.02:
        return RIGHT
    return NONE


def run_policy(env, policy, seed):
    obs, info = env.reset(seed=seed)
    visible, steps, total = 0, 0, 0.0
    while True:
        obs, r, terminated, truncated, info = env.step(policy(info))
        steps += 1
        visible += info["smoke_visible"]
        total += r
        if terminated or truncated:
            return visible, steps, total, info


def test_following_the_centroid_keeps_the_smoke_hard_left_loses_it():
    # Fixed start 40 m downwind on the plume's centre line, steady wind: following the centroid
    # flies up the plume to the source; hard left leaves it sideways.
    env = PlumeTrackEnv(obs_size=64, scenarios=["S"], randomise=False)
    visible_f, steps_f, total_f, end_f = run_policy(env, centroid_action, 1)
    visible_l, steps_l, total_l, end_l = run_policy(env, lambda info: HARD_LEFT, 1)
    assert end_l["end"] == "smoke_lost", end_l
    assert end_l["lost_s"] >= env.params["lost_timeout_s"] - 1e-9
    assert end_f["end"] in ("source_reached", "time_limit"), end_f
    assert visible_f >= 0.9 * steps_f, (visible_f, steps_f)
    assert visible_f >= 3 * visible_l, (visible_f, visible_l)
    assert total_f > total_l


def test_leaving_the_plume_ends_the_episode_when_outside_timeout_is_set():
    # Hard left from the centre line: by default the episode runs until the smoke is out of view;
    # with outside_timeout_s it ends once the drone has been outside the plume for longer, while
    # the smoke is still in view.
    def run(**opts):
        env = PlumeTrackEnv(obs_size=64, scenarios=["S"], randomise=False, **opts)
        _, info = env.reset(seed=1)
        assert info["inside_plume"] and info["outside_s"] == 0.0, info
        infos = []
        while True:
            _, _, terminated, truncated, info = env.step(HARD_LEFT)
            infos.append(info)
            if terminated or truncated:
                return infos

    default = run()
    assert default[-1]["end"] == "smoke_lost"
    first_out = next(i for i, info in enumerate(default) if not info["inside_plume"])
    ended = run(outside_timeout_s=0.3)
    assert ended[-1]["end"] == "outside_plume", ended[-1]
    assert len(ended) == first_out + 4, (len(ended), first_out)
    assert ended[-1]["outside_s"] == pytest.approx(0.4) and ended[-1]["smoke_visible"]
    with pytest.raises(ValueError, match="outside_timeout_s"):
        PlumeTrackEnv(outside_timeout_s=-1.0)


def block_majority(mask, side):
    """An independent oracle for an integer ratio: each output pixel is the majority (at least half)
    of its block."""
    k = mask.shape[0] // side
    blocks = (mask > 0).reshape(side, k, side, k).mean(axis=(1, 3))
    return np.where(blocks >= 0.5, 255, 0).astype(np.uint8)


def test_the_observation_is_the_rendered_mask_reduced_by_the_controllers_function():
    env = TrackingEnv(seed=3, obs_size=64, frame_stack=3, scenarios=["UH"])
    assert env.params["render_side"] == 320
    for i in range(25):
        obs, _, term, trunc, info = env.step(i % 7)
        if term or trunc:
            env.reset()
            continue
        rendered = np.frombuffer(env.rendered_mask(), np.uint8).reshape(320, 320)
        newest = np.frombuffer(obs, np.uint8).reshape(3, 64, 64)[-1]
        reduced = np.frombuffer(plumetrack_sim.reduce_mask(env.rendered_mask(), 320, 320, 64), np.uint8).reshape(64, 64)
        assert np.array_equal(reduced, block_majority(rendered, 64))
        if info["smoke_visible"]:
            assert np.array_equal(newest, reduced), f"step {i}: the newest frame is the reduction of what was rendered"
    with pytest.raises(ValueError, match="reduce_mask: 10 bytes is not 4 x 4"):
        plumetrack_sim.reduce_mask(b"\0" * 10, 4, 4, 2)


def test_perception_errors_and_random_winds_change_the_episodes_they_are_asked_to():
    base = dict(obs_size=32, scenarios=["UH"], max_episode_s=20)

    def rendered(**extra):
        env = TrackingEnv(seed=5, **base, **extra)
        return [np.frombuffer(env.rendered_mask(), np.uint8).copy()] + [
            np.frombuffer((env.step(NONE), env.rendered_mask())[1], np.uint8).copy() for _ in range(10)]

    exact = rendered()
    assert all(np.array_equal(a, b) for a, b in zip(exact, rendered(noise={})))
    grown = rendered(noise={"boundary_px_mean": 3.0})
    assert sum(int((g > 0).sum()) for g in grown) > sum(int((e > 0).sum()) for e in exact), "a dilated mask has more smoke"
    missed = rendered(noise={"miss_prob": 1.0})
    assert all(not m.any() for m in missed[1:]), "every frame missed"
    late = TrackingEnv(seed=5, **base, noise={"latency_s": 0.05})
    assert late.params["noise"]["latency_s"] == 0.05
    with pytest.raises(ValueError, match="noise.miss_prob must be within"):
        TrackingEnv(**base, noise={"miss_prob": 2.0})
    with pytest.raises(ValueError, match="latency_s"):
        TrackingEnv(**base, dt_s=0.1, noise={"latency_s": 0.2})
    with pytest.raises(ValueError, match="unknown field `blur`"):
        TrackingEnv(**base, noise={"blur": 1.0})

    def positions(**extra):
        env = TrackingEnv(seed=9, **base, **extra)
        return [env.step(NONE)[4]["position"] for _ in range(40)]

    assert positions() == positions(), "same seed, same episode"
    assert positions() != positions(randomise_wind=True), "a drawn wind moves the vehicle otherwise"
