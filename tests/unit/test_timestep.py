"""The adaptive Δt controller (softgrain.timestep) on its own: the rules of the [time]
section of docs/scenario.md, step by step."""

from softgrain.config import TimeConfig
from softgrain.timestep import GROW_AFTER, MAX_GROW_AFTER, TimeStep


def control(**time) -> TimeStep:
    return TimeStep.of(TimeConfig(**{"dt": 1e-6, **time}))


def test_a_failure_halves_until_dt_min_and_then_changes_nothing():
    ts = control(dt_min=2.5e-7)
    assert ts.failed(1e-6) and ts.dt == 5e-7 and ts.retries == 1
    assert ts.failed(5e-7) and ts.dt == 2.5e-7 and ts.retries == 2
    before = ts.state()
    assert not ts.failed(2.5e-7)  # 1.25e-7 < dt_min
    assert ts.state() == before


def test_default_dt_min_allows_ten_halvings():
    ts = control()
    dt = 1e-6
    for _ in range(10):
        assert ts.failed(dt)
        dt = ts.dt
    assert dt == 1e-6 / 1024 and not ts.failed(dt)


def test_dt_grows_after_a_streak_of_easy_steps_up_to_dt_max():
    ts = control(dt_max=3e-6)
    for _ in range(GROW_AFTER - 1):
        ts.succeeded(1e-6, largest_move=0.01)
    assert ts.dt == 1e-6
    ts.succeeded(1e-6, largest_move=0.01)
    assert ts.dt == 2e-6 and ts.streak == 0 and ts.last == 1e-6
    for _ in range(GROW_AFTER):
        ts.succeeded(2e-6, largest_move=0.02)
    assert ts.dt == 3e-6  # capped at dt_max
    for _ in range(GROW_AFTER):
        ts.succeeded(3e-6, largest_move=0.03)
    assert ts.dt == 3e-6


def test_without_dt_max_the_first_step_is_the_largest():
    ts = control()
    for _ in range(3 * GROW_AFTER):
        ts.succeeded(1e-6, largest_move=0.0)
    assert ts.dt == 1e-6


def test_growth_waits_while_the_doubled_step_would_break_the_cfl_rule():
    ts = control(dt_max=4e-6, max_cell_fraction=0.5)
    for _ in range(GROW_AFTER):
        ts.succeeded(1e-6, largest_move=0.3)  # 0.6 cells at 2 µs
    assert ts.dt == 1e-6
    ts.succeeded(1e-6, largest_move=0.25)  # exactly 0.5 cells at 2 µs: allowed
    assert ts.dt == 2e-6


def test_a_short_landing_step_scales_the_cfl_estimate():
    ts = control(dt_max=4e-6)
    for _ in range(GROW_AFTER - 1):
        ts.succeeded(1e-6, largest_move=0.0)
    ts.succeeded(1e-7, largest_move=0.03)  # a cut step: 0.03 cells in 0.1 µs is 0.6 cells at 2 µs
    assert ts.dt == 1e-6


def test_a_failure_restarts_the_streak_and_doubles_the_wait():
    ts = control(dt_max=4e-6)
    for _ in range(GROW_AFTER - 1):
        ts.succeeded(1e-6, largest_move=0.0)
    assert ts.failed(1e-6) and ts.grow_after == 2 * GROW_AFTER
    for _ in range(2 * GROW_AFTER - 1):
        ts.succeeded(5e-7, largest_move=0.0)
    assert ts.dt == 5e-7
    ts.succeeded(5e-7, largest_move=0.0)
    assert ts.dt == 1e-6 and ts.grow_after == GROW_AFTER  # the growth halves the wait again


def test_the_wait_is_bounded():
    ts = control(dt_min=1e-12)
    dt = 1e-6
    for _ in range(10):  # 8 · 2^10 would be 8192
        assert ts.failed(dt)
        dt = ts.dt
    assert ts.grow_after == MAX_GROW_AFTER


def test_state_round_trip():
    ts = control(dt_max=4e-6)
    ts.failed(1e-6)
    ts.succeeded(5e-7, largest_move=0.1)
    other = control(dt_max=4e-6)
    other.restore(ts.state())
    assert other == ts


def test_no_attempt_is_longer_than_the_rotation_limit_and_none_is_a_retry():
    ts = control(dt_max=4e-6, dt_min=2.5e-7)
    ts.succeeded(1e-6, largest_move=0.0, stable_dt=3e-7)
    assert ts.attempt == 3e-7 and ts.dt == 1e-6 and ts.retries == 0 and ts.grow_after == GROW_AFTER
    ts.succeeded(3e-7, largest_move=0.0, stable_dt=1e-7)  # below dt_min: the run tries dt_min
    assert ts.attempt == 2.5e-7
    ts.succeeded(2.5e-7, largest_move=0.0, stable_dt=2e-6)  # the limit moves on: the attempt follows
    assert ts.attempt == 1e-6


def test_a_failure_under_the_limit_halves_the_attempt_and_the_state_keeps_the_limit():
    ts = control(dt_max=4e-6)
    ts.succeeded(1e-6, largest_move=0.0, stable_dt=6e-7)
    assert ts.failed(ts.attempt) and ts.attempt == 3e-7
    assert ts.dt == 1e-6 and ts.stable_scale == 0.5  # the limit's scale halved, not Δt
    restored = control(dt_max=4e-6)
    restored.restore(ts.state())
    assert restored.state() == ts.state() and restored.attempt == ts.attempt
    old = {k: v for k, v in ts.state().items() if k not in ("stable", "stable_scale")}  # from before the limit
    restored.restore(old)
    assert restored.stable == float("inf") and restored.stable_scale == 1.0


def test_after_a_failure_under_the_limit_the_steps_follow_the_limit_at_its_scale():
    """The wart this pins: the failure used to set Δt to half the capped attempt, so a limit
    that then rose tenfold was followed from 0.3 µs by one doubling per streak."""
    ts = control(dt_max=4e-6)
    ts.succeeded(1e-6, largest_move=0.0, stable_dt=6e-7)
    assert ts.failed(6e-7) and ts.grow_after == 2 * GROW_AFTER
    ts.succeeded(3e-7, largest_move=0.0, stable_dt=6e-6)  # the limit rises past Δt
    assert ts.attempt == 1e-6  # Δt again: 0.5 × 6 µs is above it
    ts.succeeded(1e-6, largest_move=0.0, stable_dt=1.2e-6)  # and falls
    assert ts.attempt == 6e-7  # half the limit
    for _ in range(2 * GROW_AFTER - 2):
        ts.succeeded(6e-7, largest_move=0.0, stable_dt=1.2e-6)
    assert ts.stable_scale == 1.0 and ts.dt == 1e-6 and ts.attempt == 1e-6  # growth gave the scale back first
    assert ts.grow_after == GROW_AFTER


def test_a_failure_of_an_attempt_the_limit_did_not_set_halves_dt():
    ts = control(dt_max=4e-6)
    ts.succeeded(1e-6, largest_move=0.0, stable_dt=3e-6)
    assert ts.failed(1e-6) and ts.dt == 5e-7 and ts.stable_scale == 1.0
    assert ts.failed(2e-7) and ts.dt == 1e-7  # a step cut to land on a stop: Δt too
