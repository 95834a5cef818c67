"""How fast quadpilot flies, against a baseline measured in the same run.

    python benchmarks/bench_speed.py            # the full figures (about a minute)
    python benchmarks/bench_speed.py --quick    # shorter flights, the same lines (no cold fly)

Prints RK4 steps per second of the compiled open-loop loop for a 60 s flight at dt = 1 ms, the same
flight through ``scipy.integrate.solve_ivp`` (one call per 1 ms step with the rotor speeds held, the
way a Python simulator drives it, on quadpilot's own compiled right-hand side) and their ratio; a 60
s closed-loop flight (cascade PD toward a set-point schedule), calm and in moderate turbulence with
aerodynamics (and their ratio), and flown on typical sensors through the EKF and the complementary
filter (and their ratio to flying on the truth); batched flights of 1000 vehicles, calm and windy;
the paper-square mission end to end through the Python guidance loop (simulated seconds per wall
second) and the wall time of ``quadpilot fly`` from the shell, cold (empty compile cache) and warm;
and the compile time of a first call and the start time with the cache warm. Numbers, never
pass/fail: this machine is shared and noisy, so each timing is the best of several repeats.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp

import quadpilot as qp
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core.dynamics import derivatives, quaternion_from_euler
from quadpilot.guidance.avoidance import HurdleMap
from quadpilot.simulation import Attitude, pack_params

DT = 0.001
ATMOSPHERES: tuple[Literal["coesa76", "none"], ...] = ("coesa76", "none")


def best_of(repeats: int, run: Callable[[], object]) -> float:
    """The shortest wall time of ``repeats`` runs, s."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return min(times)


def flight_runner(vehicle: qp.Vehicle, environment: qp.Environment, state0: np.ndarray,
                  schedule: np.ndarray, attitude_model: Attitude = "quaternion"
                  ) -> Callable[[], qp.Flight]:
    """A call that flies the whole ``schedule`` open-loop."""
    seconds = schedule.shape[0] * DT
    return lambda: qp.open_loop(vehicle, state0, schedule, seconds, environment=environment,
                                attitude_model=attitude_model)


def closed_loop_runner(vehicle: qp.Vehicle, environment: qp.Environment, state0: np.ndarray,
                       setpoints: np.ndarray, attitude_model: Attitude = "quaternion"
                       ) -> Callable[[], qp.Flight]:
    """A call that flies the cascade controller through the whole set-point schedule."""
    seconds = setpoints.shape[0] * DT
    return lambda: qp.fly_to(vehicle, state0, setpoints, seconds, environment=environment,
                             attitude_model=attitude_model)


def setpoint_schedule(seconds: float) -> np.ndarray:
    """[x, y, altitude, yaw] rows: a 5 m square at 10 m, a new corner every 10 s, then a climb."""
    corners = np.array([[5, 0, 10, 0], [5, 5, 10, 0.5], [0, 5, 10, 1.0], [0, 0, 10, 0],
                        [0, 0, 12, 0], [0, 0, 10, 0]], dtype=float)
    rows = np.arange(round(seconds / DT))
    return np.asarray(corners[(rows * DT // 10).astype(int) % len(corners)])


def rotor_schedule(vehicle: qp.Vehicle, environment: qp.Environment, seconds: float) -> np.ndarray:
    """Hover with cosine-modulated pitch and roll torques: a busy flight whose attitude stays
    bounded (a cosine torque gives a bounded angle), so it runs for any length without diverging."""
    t = np.arange(round(seconds / DT)) * DT
    hover_squared = vehicle.hover_rotor_speed(environment, 10.0) ** 2
    pitch = 0.01 * hover_squared * np.cos(2 * np.pi * 0.5 * t)
    roll = 0.01 * hover_squared * np.cos(2 * np.pi * 0.3 * t)
    squares = np.column_stack(
        [hover_squared + pitch, hover_squared - roll, hover_squared - pitch, hover_squared + roll]
    )
    return np.asarray(np.sqrt(squares))


def scipy_baseline(vehicle: qp.Vehicle, environment: qp.Environment, state0: np.ndarray,
                   schedule: np.ndarray) -> np.ndarray:
    """The same flight with solve_ivp (RK45) once per step, rotor speeds held over the step, on
    the paper's Euler-rate right-hand side (the quaternion entries stay put)."""
    params = pack_params(vehicle, environment, attitude_model="euler")
    state = np.concatenate([state0, schedule[0], quaternion_from_euler(*state0[9:12])])
    command = np.empty(4)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty(S.SIZE)
        derivatives(y, command, False, params, 0.0, 0.0, 0.0, out)
        return out

    for i in range(schedule.shape[0]):
        command[:] = np.clip(schedule[i], params[P.ROTOR_SPEED_MIN], params[P.ROTOR_SPEED_MAX])
        solution = solve_ivp(rhs, (i * DT, (i + 1) * DT), state, method="RK45", rtol=1e-9,
                             atol=1e-9)
        state = solution.y[:, -1]
    return np.asarray(state[:12])


def start_times() -> tuple[float, float]:
    """Wall time of importing quadpilot and flying 1 s open-loop and 1 s closed-loop, with an
    empty and with a warm compile cache."""
    script = textwrap.dedent(
        """
        import time
        started = time.perf_counter()
        import numpy as np
        import quadpilot as qp
        vehicle = qp.Vehicle.preset("luukkonen2011")
        qp.open_loop(vehicle, np.zeros(12), [vehicle.hover_rotor_speed()] * 4, 1.0)
        qp.fly_to(vehicle, np.zeros(12), [1.0, 0.0, 1.0, 0.0], 1.0)
        print(time.perf_counter() - started)
        """
    )
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = [
            float(subprocess.run([sys.executable, "-c", script], env=env, check=True,
                                 capture_output=True, text=True).stdout)
            for _ in range(3)
        ]
    return runs[0], min(runs[1:])


def planning_time() -> float:
    """Mean wall time of one shortest-route plan over the legs of the hurdle suite, ms: each
    map's visibility graph is built by its first plan and reused by the later ones, as a flight
    and a sweep use it (``bench_planning.py`` times the two apart)."""
    suite = Path(__file__).resolve().parent.parent / "scenarios" / "suite"
    plans = []
    for path in sorted(suite.glob("*.yaml")):
        scenario = qp.load_scenario(path)
        for here, there in itertools.pairwise(scenario.positions):
            plans.append((HurdleMap(scenario), (here[0], here[1]), (there[0], there[1])))
    started = time.perf_counter()
    for hurdle_map, start, end in plans:
        hurdle_map.shortest_route(start, end, hurdle_map.relevant(0.0))
    return (time.perf_counter() - started) / len(plans) * 1e3


# the `quadpilot` console script (quadpilot._launch.run), run by this interpreter: the command as
# a user types it, whatever this interpreter's scripts folder holds
QUADPILOT = [sys.executable, "-c", "from quadpilot._launch import run; run()"]


def shell_fly_times(cold: bool = True) -> tuple[float | None, float]:
    """Wall time of ``quadpilot fly`` (the default, paper-hurdle) from the shell, empty cache
    then warm; without ``cold``, warm only (the compile cache of the code base, warmed by one
    untimed run), and None for the empty cache's."""
    with tempfile.TemporaryDirectory() as scratch:
        env = dict(os.environ)
        if cold:
            env["NUMBA_CACHE_DIR"] = os.path.join(scratch, "cache")
        times = []
        for run in range(3 if cold else 2):
            started = time.perf_counter()
            subprocess.run([*QUADPILOT, "fly", "--out",
                            os.path.join(scratch, f"out{run}")], env=env, check=True,
                           capture_output=True)
            times.append(time.perf_counter() - started)
    return (times[0] if cold else None), min(times[1:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="shorter flights, fewer repeats, no cold `quadpilot fly`")
    args = parser.parse_args()
    seconds, baseline_seconds, repeats = (6.0, 1.0, 3) if args.quick else (60.0, 60.0, 5)

    cold, warm = start_times()
    print(f"first call, empty cache (import + compile + two 1 s flights): {cold:6.2f} s")
    print(f"start with the cache warm (import + two 1 s flights):         {warm:6.2f} s")

    vehicle = qp.Vehicle.preset("luukkonen2011", aerodynamics=None)  # the paper's model
    state0 = np.zeros(12)
    state0[2] = -10.0
    steps = round(seconds / DT)
    for atmosphere in ATMOSPHERES:
        environment = qp.Environment(atmosphere=atmosphere, ground=False)
        schedule = rotor_schedule(vehicle, environment, seconds)
        qp.open_loop(vehicle, state0, schedule[:10], 10 * DT, environment=environment)  # warm-up
        compiled = best_of(repeats, flight_runner(vehicle, environment, state0, schedule))
        print(f"compiled RK4 loop, {seconds:g} s flight, atmosphere={atmosphere:8s}"
              f" {steps / compiled:12,.0f} steps/s  ({seconds / compiled:,.0f}x real time)")

    for atmosphere in ATMOSPHERES:
        environment = qp.Environment(atmosphere=atmosphere, ground=False)
        setpoints = setpoint_schedule(seconds)
        qp.fly_to(vehicle, state0, setpoints[:10], 10 * DT, environment=environment)  # warm-up
        closed = best_of(repeats, closed_loop_runner(vehicle, environment, state0, setpoints))
        print(f"closed loop (cascade PD), {seconds:g} s flight, atmosphere={atmosphere:8s}"
              f" {steps / closed:12,.0f} steps/s  ({seconds / closed:,.0f}x real time)")

    # the attitude kernels side by side: the quaternion (the default, any attitude) against the
    # paper's Euler rates (eq. 2), open and closed loop, calm and drag-free
    calm_air = qp.Environment(ground=False)
    schedule = rotor_schedule(vehicle, calm_air, seconds)
    setpoints = setpoint_schedule(seconds)
    kernels = {}
    for model in ("quaternion", "euler"):
        kernels[f"open loop, {model}"] = flight_runner(vehicle, calm_air, state0, schedule, model)
        kernels[f"closed loop, {model}"] = closed_loop_runner(vehicle, calm_air, state0,
                                                              setpoints, model)
    for preset in ("geometric", "pid", "robust"):
        kernels[f"closed loop, quaternion, {preset} controller"] = functools.partial(
            qp.fly_to, vehicle, state0, setpoints, seconds, environment=calm_air,
            controller=qp.Controller.preset(preset))
    for estimator in ("ekf", "complementary"):  # flying on what the sensors tell
        kernels[f"closed loop, quaternion, typical sensors + {estimator}"] = functools.partial(
            qp.fly_to, vehicle, state0, setpoints, seconds, environment=calm_air,
            sensors=qp.Sensors(preset="typical"), estimator=qp.Estimator(type=estimator))
    for runner in kernels.values():
        runner()  # compiled and warm
    speeds = {name: steps / best_of(repeats, runner) for name, runner in kernels.items()}
    for name, rate in speeds.items():
        print(f"attitude kernel: {name:58s} {rate:12,.0f} steps/s")
    for loop in ("open loop", "closed loop"):
        print(f"quaternion kernel / Euler kernel, {loop}, same run: "
              f"{speeds[f'{loop}, quaternion'] / speeds[f'{loop}, euler']:.2f}x")
    for preset in ("geometric", "pid", "robust"):
        ratio = (speeds[f"closed loop, quaternion, {preset} controller"]
                 / speeds["closed loop, quaternion"])
        print(f"{preset} controller / paper cascade, closed loop, same run: {ratio:.2f}x")
    for estimator in ("ekf", "complementary"):
        ratio = (speeds[f"closed loop, quaternion, typical sensors + {estimator}"]
                 / speeds["closed loop, quaternion"])
        target = " (issue 13's target: at least 0.4 M steps/s)" if estimator == "ekf" else ""
        print(f"typical sensors + {estimator} / the truth, closed loop, same run: {ratio:.2f}x"
              f"{target}")

    # the real air: the same flight with the preset's aerodynamics in a 5 m/s west wind with
    # moderate Dryden turbulence, against the calm, drag-free loop measured beside it
    calm_vehicle = qp.Vehicle.preset("luukkonen2011", aerodynamics=None)
    windy_vehicle = qp.Vehicle.preset("luukkonen2011")
    calm = qp.Environment(ground=False)
    windy = qp.Environment(ground=False, wind=qp.Wind(speed=5.0, from_direction=270.0,
                                                      turbulence="moderate", seed=1))
    setpoints = setpoint_schedule(seconds)
    runners = {"calm, drag-free": closed_loop_runner(calm_vehicle, calm, state0, setpoints),
               "moderate turbulence + aerodynamics": closed_loop_runner(windy_vehicle, windy,
                                                                         state0, setpoints)}
    for runner in runners.values():
        runner()  # compiled and warm
    rates = {name: steps / best_of(repeats, runner) for name, runner in runners.items()}
    for name, rate in rates.items():
        print(f"closed loop, {seconds:g} s flight, {name:36s} {rate:12,.0f} steps/s")
    print(f"closed loop in the real air / calm loop, same run: "
          f"{rates['moderate turbulence + aerodynamics'] / rates['calm, drag-free']:.2f}x")

    from quadpilot.batch import fly_batch

    vehicles = 1000
    batch_seconds = 1.0 if args.quick else 5.0
    targets = np.tile([1.0, 0.0, 10.0, 0.0], (vehicles, 1))
    targets[:, 0] = np.linspace(0.0, 2.0, vehicles)
    batch_steps = round(batch_seconds / DT)
    for atmosphere in ATMOSPHERES:
        environment = qp.Environment(atmosphere=atmosphere, ground=False)
        fly_batch(vehicle, state0, targets[:2], 10 * DT, environments=environment)  # warm-up
        batched = best_of(3, lambda: fly_batch(
            vehicle, state0, targets, batch_seconds, environments=environment,  # noqa: B023
            record_every=batch_steps))
        print(f"batched set-point flights, N = {vehicles}, {batch_seconds:g} s each, "
              f"atmosphere={atmosphere:8s} {vehicles * batch_steps / batched:12,.0f} "
              "vehicle-steps/s")
    windy_batch = best_of(3, lambda: fly_batch(
        windy_vehicle, state0, targets, batch_seconds, environments=windy,
        record_every=batch_steps))
    print(f"batched set-point flights, N = {vehicles}, {batch_seconds:g} s each, moderate "
          f"turbulence + aerodynamics {vehicles * batch_steps / windy_batch:12,.0f} "
          "vehicle-steps/s")

    qp.fly("paper-square")  # compiled and warm
    mission_wall = best_of(repeats, lambda: qp.fly("paper-square"))
    simulated = float(qp.fly("paper-square").flight.t[-1])
    print(f"paper-square mission through the guidance loop ({simulated:.1f} s simulated):"
          f" {simulated / mission_wall:,.0f}x real time ({mission_wall * 1e3:.0f} ms)")
    suite = Path(__file__).resolve().parent.parent / "scenarios" / "suite"
    hurdles = qp.load_scenario(suite / "10-square-with-hurdles.yaml")
    qp.fly(hurdles)
    hurdle_wall = best_of(repeats, lambda: qp.fly(hurdles))
    hurdle_time = float(qp.fly(hurdles).flight.t[-1])
    print(f"square-with-hurdles mission, geometric avoider ({hurdle_time:.1f} s simulated):"
          f" {hurdle_time / hurdle_wall:,.0f}x real time ({hurdle_wall * 1e3:.0f} ms)")
    print(f"planning a detour (visibility graph + Dijkstra), per replan: {planning_time():.2f} ms")
    cold_fly, warm_fly = shell_fly_times(cold=not args.quick)  # (compiling all of it: 40 s)
    cold_text = "not timed with --quick" if cold_fly is None else f"{cold_fly:.2f} s"
    print(f"`quadpilot fly` from the shell (import, fly, write log and figures): cold"
          f" {cold_text}, warm {warm_fly:.2f} s")

    environment = qp.Environment(atmosphere="coesa76", ground=False)
    schedule = rotor_schedule(vehicle, environment, seconds)
    baseline_steps = round(baseline_seconds / DT)
    scipy_baseline(vehicle, environment, state0, schedule[:10])  # warm-up: scipy and the rhs
    started = time.perf_counter()
    final = scipy_baseline(vehicle, environment, state0, schedule[:baseline_steps])
    baseline = time.perf_counter() - started
    flight = qp.open_loop(vehicle, state0, schedule[:baseline_steps], baseline_seconds,
                          environment=environment)
    compiled = best_of(repeats, flight_runner(vehicle, environment, state0,
                                              schedule[:baseline_steps]))
    print(f"scipy solve_ivp per step (RK45), {baseline_seconds:g} s flight, coesa76"
          f" {baseline_steps / baseline:12,.0f} steps/s  ({baseline_seconds / baseline:,.1f}x"
          " real time)")
    print(f"compiled / solve_ivp on that flight: {baseline / compiled:,.0f}x faster; final states"
          f" differ by {np.abs(flight.states[-1] - final).max():.1e}")


if __name__ == "__main__":
    main()
