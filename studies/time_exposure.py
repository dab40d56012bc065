"""The paper's time exposures (Figs. 7 and 8) made again from the dynamics node's markers.

The paper photographed a light on the spin axis of its spin table for 5 s, an
impulse applied at 1 s: with the damper the coning circles (about 1/3 s each)
spiral in (Fig. 7), without it they go on (Fig. 8). Here the real ``dynamics``
node runs twice with the shipped spin table, the ``recorder`` node recording its
``visualization`` markers and ``damper_state`` into a bag, an impulse of 0.3 rad/s
lateral rate at 1 s:

- "with damper": the shipped slider;
- "without damper": a slider of negligible effect, its mass 1e6 times smaller
  with the stiffness and damping scaled alike (the same omega_n / p and lambda),
  so the body alone cones.

Each panel draws the ``trace`` marker stamped nearest 5 s (the exposure 0..5 s) as
seen along the inertial spin axis: the light's sideways offset from the axis at
t = 0, in millimetres at the light's distance 2 a. The title gives the nutation
angle damper_state reports at the start and the end of the exposure.

    python -m studies.time_exposure --out out/time-exposure [--png docs/time_exposure.png]

writes the two bags and the picture (default ``docs/time_exposure.png``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: Lateral rate the impulse gives [rad/s] (the shipped initial.r, the paper's r0).
LATERAL_RATE = 0.3
IMPULSE_TIME = 1.0  # [s], the paper's
EXPOSURE = 5.0  # [s], the paper's
#: Scale of the slider's mass, stiffness and damping for the run "without damper".
NO_DAMPER_SCALE = 1e-6


@dataclass(frozen=True)
class ExposureRun:
    """A recorded run: its bag and what the node sent."""

    bag: Path
    steps: int  # output steps integrated [1]
    markers: int  # MarkerArray messages published [1]
    wall: float  # wall-clock span of the run [s]


def without_damper(values: dict[str, Any]) -> dict[str, Any]:
    """The overrides of a slider with no effect: mass, K and c scaled alike."""
    return {
        k: float(values[k]) * NO_DAMPER_SCALE
        for k in ("slider.mass", "slider.stiffness", "slider.damping")
    }


def _spin_until(executor: Any, condition: Any, what: str, limit: float = 120.0) -> None:
    deadline = time.monotonic() + limit
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {limit:g} s waiting for {what}")
        executor.spin_once(timeout_sec=0.005)


def _impulse_at_one_second(executor: Any, dynamics: Any) -> None:
    """Schedule the impulse giving LATERAL_RATE about body z at IMPULSE_TIME."""
    from nutation_msgs.srv import ApplyImpulse

    client = dynamics.create_client(ApplyImpulse, "apply_impulse")
    request = ApplyImpulse.Request(time=IMPULSE_TIME)
    request.impulse.z = float(dynamics._params.inertia_transverse) * LATERAL_RATE
    if not client.wait_for_service(timeout_sec=30.0):
        raise TimeoutError("apply_impulse is not available")
    future = client.call_async(request)
    _spin_until(executor, future.done, "apply_impulse")
    if not future.result().success:
        raise RuntimeError(f"impulse refused: {future.result().message}")


def _drain(executor: Any, dynamics: Any, recorder: Any) -> int:
    """End the run: time held, the recorder takes what is still queued (the markers
    go on at their rate: done once the recorder holds every one sent). Returns the
    output steps sent."""
    from rclpy.parameter import Parameter

    dynamics.set_parameters([Parameter("paused", value=True)])
    sent = int(dynamics._step)

    def recorded(topic: str) -> int:
        stats = recorder.stats.get(topic)
        return stats.received if stats is not None else 0

    _spin_until(
        executor,
        lambda: (
            recorded("/damper_state") >= sent
            and recorded("/visualization") == dynamics._markers.published
        ),
        "the recorder",
    )
    return sent


def record_exposure_run(
    bag: Path,
    *,
    duration: float,
    overrides: dict[str, Any] | None = None,
    time_scale: float = 1.0,
) -> ExposureRun:
    """Run the dynamics node (initial lateral rate 0, the impulse at 1 s, clock mode
    "publish" so stamps are simulation time) for ``duration`` [s of simulation time]
    with the recorder node recording ``damper_state``, ``visualization`` and
    ``decay_prediction`` into ``bag``; both in one private rclpy context."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from nutation_sim.nodes.dynamics import DynamicsNode
    from nutation_sim.nodes.recorder import RecorderNode

    values = {
        "initial.r": 0.0,
        "clock_mode": "publish",
        "time_scale": time_scale,
        "wait_for_subscribers": 1,
        **(overrides or {}),
    }
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        recorder = RecorderNode(
            context=context,
            parameter_overrides=[
                Parameter("output", value=str(bag)),
                Parameter("topics", value=["damper_state", "visualization", "decay_prediction"]),
            ],
        )
        dynamics = DynamicsNode(
            context=context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
        )
        for node in (recorder, dynamics):
            executor.add_node(node)
        _impulse_at_one_second(executor, dynamics)
        markers = dynamics._markers
        _spin_until(executor, lambda: dynamics._step > 0, "the recorder to subscribe")
        start = time.monotonic()
        _spin_until(executor, lambda: dynamics._run.now >= duration, "the run", 600.0)
        wall = time.monotonic() - start
        run = ExposureRun(bag, _drain(executor, dynamics, recorder), markers.published, wall)
        recorder.close()
        for node in (dynamics, recorder):
            executor.remove_node(node)
            node.destroy_node()
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return run


@dataclass(frozen=True)
class Exposure:
    """The trace of one MarkerArray and the nutation angle around it."""

    stamp: float  # [s]
    tips: list[tuple[float, float, float]]  # trace points minus the body's origin [m]
    angle_start: float  # damper_state nutation angle just after the impulse [rad]
    angle_end: float  # ... and at the trace's last point [rad]


def read_exposure(bag: Path, at: float = EXPOSURE) -> Exposure:
    """The ``trace`` marker stamped nearest ``at`` [s] in ``bag``, relative to the
    body's origin (the ``body`` marker's position)."""
    from nutation_sim.bag import BagReader

    def seconds(stamp: Any) -> float:
        return float(stamp.sec) + 1e-9 * float(stamp.nanosec)

    with BagReader(bag) as reader:
        arrays = [m.data for m in reader.messages(["/visualization"], raw=False)]
        states = [m.data for m in reader.messages(["/damper_state"], raw=False)]
    if not arrays:
        raise ValueError(f"{bag}: no /visualization messages")
    best = min(arrays, key=lambda a: abs(seconds(a.markers[0].header.stamp) - at))
    by_ns = {m.ns: m for m in best.markers}
    o = by_ns["body"].pose.position
    tips = [(p.x - o.x, p.y - o.y, p.z - o.z) for p in by_ns["trace"].points]
    stamp = seconds(by_ns["trace"].header.stamp)
    angle = {round(seconds(s.header.stamp), 6): float(s.nutation_angle) for s in states}
    after = [a for t, a in sorted(angle.items()) if IMPULSE_TIME < t <= stamp]
    if not after:
        raise ValueError(f"{bag}: no damper_state between the impulse and {stamp:.3f} s")
    return Exposure(stamp, tips, after[0], angle.get(round(stamp, 6), after[-1]))


def render(exposures: Sequence[tuple[str, Exposure]], png: Path) -> None:
    """Side-by-side panels of the traces seen along the inertial x axis [mm]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(exposures), figsize=(4.6 * len(exposures), 5.3))
    # One scale for all panels, each centred on its trace.
    reach = 0.55e3 * max(
        max(max(p[k] for p in e.tips) - min(p[k] for p in e.tips) for k in (1, 2))
        for _, e in exposures
    )
    for ax, (title, e) in zip(axes, exposures, strict=True):
        ys = [1e3 * y for _, y, _ in e.tips]
        zs = [1e3 * z for _, _, z in e.tips]
        cy, cz = 0.5 * (max(ys) + min(ys)), 0.5 * (max(zs) + min(zs))
        ax.set_facecolor("black")
        ax.plot(ys, zs, color="#fff27a", linewidth=0.9)
        ax.set_aspect("equal")
        ax.set_xlim(cy - 1.1 * reach, cy + 1.1 * reach)
        ax.set_ylim(cz - 1.1 * reach, cz + 1.1 * reach)
        ax.set_xlabel("inertial y [mm]")
        ax.set_ylabel("inertial z [mm]")
        ax.set_title(
            f"{title}\nnutation angle {math.degrees(e.angle_start):.2f} deg at 1 s, "
            f"{math.degrees(e.angle_end):.3f} deg at {e.stamp:.2f} s",
            fontsize=9,
        )
    fig.suptitle(
        "Spin-axis light, 5 s exposure, impulse at 1 s (dynamics node markers, recorded bag)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.96))
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "time-exposure")
    parser.add_argument("--png", type=Path, default=ROOT / "docs" / "time_exposure.png")
    args = parser.parse_args(argv)
    from nutation_sim.nodes._parameters import shipped_defaults

    args.out.mkdir(parents=True, exist_ok=True)
    runs = {
        "with damper (Fig. 7)": {},
        "without damper (Fig. 8)": without_damper(dict(shipped_defaults())),
    }
    exposures = []
    for i, (title, overrides) in enumerate(runs.items()):
        bag = args.out / f"run{i}"
        if bag.exists():
            import shutil

            shutil.rmtree(bag)
        run = record_exposure_run(bag, duration=EXPOSURE + 0.2, overrides=overrides)
        exposure = read_exposure(bag)
        exposures.append((title, exposure))
        print(
            f"{title}: {run.steps} steps, {run.markers} marker messages in {run.wall:.1f} s; "
            f"trace at {exposure.stamp:.3f} s: {len(exposure.tips)} points, nutation angle "
            f"{exposure.angle_start:.5f} -> {exposure.angle_end:.5f} rad"
        )
    render(exposures, args.png)
    print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
