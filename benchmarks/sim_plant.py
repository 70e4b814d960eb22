"""Plant throughput: physics steps per second with the PD law and the observer in the loop.

Times ``Plant.step`` (one 10 ms control period = 10 physics steps at 1 kHz, then a
measurement) over many calls and reports the median and the worst call, as steps per second
and as the cost of one simulated second. Target: >= 20,000 steps/s (< 50 ms per simulated s).

Run: ``python benchmarks/sim_plant.py [--periods N]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mpic.sim import FoamBlock, ObserverConfig, Plant, PlantConfig, RigidSurface


def _bench(name: str, config: PlantConfig, q_d_of, periods: int) -> dict:
    plant = Plant(config)
    for k in range(20):  # warm up (numba cache load, MuJoCo allocations)
        plant.step(q_d_of(plant, k))
    plant.reset()
    times = np.empty(periods)
    cpu = np.empty(periods)
    for k in range(periods):
        q_d = q_d_of(plant, k)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        plant.step(q_d)
        times[k] = time.perf_counter() - t0
        cpu[k] = time.thread_time() - c0
    steps = config.substeps
    med, worst = np.median(times), np.max(times)
    res = {
        "scenario": name,
        "median_steps_per_s": steps / med,
        "worst_steps_per_s": steps / worst,
        "p99_steps_per_s": steps / np.percentile(times, 99),
        "ms_per_simulated_s_median": med / config.control_dt * 1e3,
        "ms_per_simulated_s_mean": times.mean() / config.control_dt * 1e3,
        "ncon_final": plant.data.ncon,
        # CPU time of this thread: excludes preemption by other processes on a shared machine
        "cpu_median_steps_per_s": steps / np.median(cpu),
        "cpu_worst_steps_per_s": steps / max(cpu.max(), 1e-9),
    }
    print(
        f"{name:28s} median {res['median_steps_per_s']:9.0f} steps/s   worst "
        f"{res['worst_steps_per_s']:7.0f} (p99 {res['p99_steps_per_s']:6.0f}) steps/s   "
        f"{res['ms_per_simulated_s_median']:6.1f} ms per simulated s (mean "
        f"{res['ms_per_simulated_s_mean']:.1f})   contacts at end: {res['ncon_final']}\n"
        f"{'':28s} CPU time: median {res['cpu_median_steps_per_s']:9.0f} steps/s   worst "
        f"{res['cpu_worst_steps_per_s']:7.0f} steps/s (this thread's CPU clock)"
    )
    return res


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=2000, help="control periods timed")
    args = ap.parse_args(argv)
    obs = ObserverConfig(force_noise_std=0.1, torque_noise_std=0.05)

    def sway(plant, k):
        return plant.config.q0 + 0.2 * np.sin(2 * np.pi * 0.5 * k * 0.01) * np.array(
            [1, 0.5, 1, 0.5, 1, 0.5, 1]
        )

    press_q = {}

    def press(plant, k):  # tool 5 mm into the object surface at z = 0.47 m under the ready pose
        key = id(plant)
        if key not in press_q:
            q = plant.config.q0.copy()
            p0, _ = plant.tool_pose(q)
            target = np.array([p0[0], p0[1], 0.465])
            for _ in range(50):  # Gauss-Newton on position, orientation kept
                p, _ = plant.tool_pose(q)
                J = plant.tool_jacobian(q)
                e = np.concatenate([target - p, np.zeros(3)])
                q = q + np.linalg.lstsq(J, e, rcond=None)[0]
            press_q[key] = q
        return press_q[key]

    out = [
        _bench("free space, moving", PlantConfig(observer=obs), sway, args.periods),
        _bench(
            "foam 500 N/m, pressing",
            PlantConfig(observer=obs, environment=FoamBlock(surface_point=(0.307, 0.0, 0.47))),
            press,
            args.periods,
        ),
        _bench(
            "rigid table, pressing",
            PlantConfig(
                observer=obs, environment=RigidSurface.table(height=0.47, center=(0.307, 0.0))
            ),
            press,
            args.periods,
        ),
    ]
    return out


if __name__ == "__main__":
    main()
