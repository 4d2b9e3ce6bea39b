"""``python -m flie_bt.vehicle_sim --world WORLD --mavlink ADDRESS [--channel HOST:PORT] ...``

Runs the loopback flight controller in the foreground until Ctrl-C (or SIGTERM). Prints one line
``vehicle-sim ready mavlink=udpout:HOST:PORT channel=tcp:HOST:PORT`` (flushed) once it listens: the
addresses a mission's ``backend.connection`` and ``backend.sim_channel`` take. ``flie-bt vehicle-sim``
calls :func:`main` with the same arguments.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """The vehicle-sim arguments (added to ``parser`` when given: the flie-bt sub-command)."""
    p = parser or argparse.ArgumentParser(
        prog="flie-bt vehicle-sim",
        description="A loopback PX4 flight controller: the PyBullet vehicle behind MAVLink, with the "
        "simulated camera on a side channel. Protocol conformance, not a flight test.",
    )
    p.add_argument("--world", required=True, metavar="WORLD", help="world YAML file (docs/worlds.md)")
    p.add_argument(
        "--mavlink",
        default="udpin:127.0.0.1:14540",
        metavar="ADDRESS",
        help="pymavlink address to serve (default udpin:127.0.0.1:14540; port 0 picks a free one)",
    )
    p.add_argument(
        "--channel",
        default="127.0.0.1:14600",
        metavar="HOST:PORT",
        help="side channel for camera frames and the lock-step clock (default 127.0.0.1:14600)",
    )
    p.add_argument("--free-run", action="store_true", help="follow the wall clock instead of lock-step")
    p.add_argument("--time-scale", type=float, default=1.0, metavar="X", help="free-run speed-up (default 1)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="camera noise seed")
    p.add_argument("--camera-size", default="848x480", metavar="WxH", help="rendered size (default 848x480)")
    p.add_argument("--hover-thrust", type=float, default=0.5, metavar="T", help="normalised hover thrust")
    p.add_argument(
        "--autopilot", choices=("px4", "ardupilot"), default="px4", help="emulated FC (default px4)"
    )
    p.add_argument("--quiet", action="store_true", help="do not log mode changes")
    p.add_argument(
        "--ros2", action="store_true", help="also publish camera and pose on ROS 2 (the ros2 extra)"
    )
    p.add_argument(
        "--ros2-camera-rate", type=float, default=10.0, metavar="HZ", help="ROS 2 frames per second"
    )
    p.add_argument("--ros2-depth", choices=("16UC1", "32FC1"), default="16UC1", help="ROS 2 depth encoding")
    p.add_argument(
        "--ros2-pose", choices=("pose", "odometry"), default="pose", help="PoseStamped or Odometry"
    )
    p.add_argument("--ros2-domain", type=int, default=-1, metavar="N", help="ROS_DOMAIN_ID (default: env)")
    return p


def main(argv: Sequence[str] | None = None, args: argparse.Namespace | None = None) -> int:
    """Run until interrupted; 0 on a clean stop, 2 on bad arguments."""
    if args is None:
        args = build_parser().parse_args(argv)
    from flie_bt.backends.pybullet import CameraParams
    from flie_bt.vehicle_sim.sim import FcParams, VehicleSim

    try:
        width, height = (int(v) for v in args.camera_size.lower().split("x"))
    except ValueError:
        print(f"error: --camera-size expects WxH, got {args.camera_size!r}", file=sys.stderr)
        return 2
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    ros2 = None
    if args.ros2:
        from flie_bt.ros2.params import Ros2Params

        ros2 = Ros2Params(pose_type=args.ros2_pose, domain_id=args.ros2_domain)
    try:
        sim = VehicleSim(
            args.world,
            mavlink_address=args.mavlink,
            channel_address=args.channel,
            lockstep=not args.free_run,
            time_scale=args.time_scale,
            autopilot=args.autopilot,
            fc=FcParams(hover_thrust=args.hover_thrust),
            camera=CameraParams(width=width, height=height, depth_source="raster"),  # RGB served always
            seed=args.seed,
            log=log,
            ros2=ros2,
            ros2_camera_rate=args.ros2_camera_rate,
            ros2_depth_encoding=args.ros2_depth,
        )
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: sim.stop(timeout=0.0))
    print(f"vehicle-sim ready mavlink={sim.mavlink_address} channel={sim.channel_address}", flush=True)
    try:
        sim.run()
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
