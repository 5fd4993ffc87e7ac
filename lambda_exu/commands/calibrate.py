"""``lambda-exu calibrate``: identify the controller's model of the robot from sensor data, write it as TOML.

The experiment (:func:`control.calibration.run_experiment`) runs on the plant of ``--robot`` (the robot as it
is); the identification (:func:`control.calibration.identify`) sees only its recording (encoders, gauges, the
commanded forces) and the nominal robot (``--nominal``, default: the default robot, with the plant's sensor data
sheet). The result is a controller-model TOML (``--out``) for ``lambda-exu run/study --model``.
"""

from __future__ import annotations

import argparse
import math
import sys

from fem_data.errors import ParameterError
from lambda_exu.commands._common import add_robot_argument, check_output_file, emit_json, finite_float

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run"]

NAME = "calibrate"
HELP = "identify the controller's model (EI, gauge sensitivity, end-effector mass, damping) from sensor data"
DESCRIPTION = (
    "Run an identification experiment on the plant (--robot: the robot as it is) through its sensors only: the "
    "carriages held at the nominal pose by a PD on the encoders while a multisine force excites them, then a free "
    "decay; from the recorded encoders, gauges and commanded forces fit the strips' Young's modulus and thickness "
    "(both links), the end-effector mass and the long link's damping (output-error least squares on the robot's "
    "model built from the nominal data, --nominal). Prints each identified value with its standard deviation, "
    "the link's EI, the gauge sensitivity and the first mode's frequency and damping, and the fit residual; "
    "writes the controller's model as TOML (--out, a subset of fem_data/default_robot.toml's keys) for "
    "`lambda-exu run/study --model`. A calibration whose data do not support the fit (too little excitation, a "
    "drive limit hit, the fit at a bound or with a large residual, a diverged simulation) is refused: nothing is "
    "written, the cause is printed, exit code 1. Exit code 2 for a user error."
)

#: the printed quantities: key, label, unit, scale for the text output
_ROWS = (
    ("EI", "EI (long link)", "N m^2", 1.0),
    ("E", "E", "GPa", 1e-9),
    ("thickness", "thickness", "mm", 1e3),
    ("gauge_sensitivity", "gauge sensitivity", "1/m", 1.0),
    ("end_effector_mass", "end-effector mass", "kg", 1.0),
    ("damping_beta", "damping beta", "ms", 1e3),
    ("first_mode_hz", "first mode", "Hz", 1.0),
    ("first_mode_damping", "first-mode damping", "%", 100.0),
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot_argument(p)
    p.add_argument("--nominal", metavar="FILE.toml", default=None,
                   help="the robot's nominal data the calibration starts from and keeps where it identifies nothing "
                        "(default: the default robot; the sensors' data sheet is the plant's)")
    p.add_argument("--out", metavar="MODEL.toml", required=True, help="the controller-model TOML to write")
    p.add_argument("--sensors", choices=("ideal", "realistic"), default=None,
                   help="sensor preset of the plant (default: the robot's own, noise-free)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="seed of the sensors' noise and of the multisine's phases (default 0)")
    p.add_argument("--amplitude", type=finite_float, default=None,
                   help="peak excitation force per carriage in N (default 60)")
    p.add_argument("--excitation", type=finite_float, default=None, help="excitation time in s (default 2)")
    p.add_argument("--decay", type=finite_float, default=None, help="free-decay time in s (default 1.5)")
    p.add_argument("--recording", metavar="FILE.npz", default=None,
                   help="also save the experiment's recording (readings and commanded forces)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from control.calibration import CalibrationError, ExperimentOptions, identify, run_experiment, write_model_toml
    from fem_data.parameters import load_robot, robot_to_dict, sensor_preset

    out = check_output_file("--out", args.out, (".toml",))
    if args.recording is not None:
        check_output_file("--recording", args.recording, (".npz",))
    if args.seed is not None and (isinstance(args.seed, bool) or args.seed < 0):
        raise ParameterError("--seed", args.seed, "an integer >= 0")
    seed = args.seed or 0
    kw = {k: v for k, v in (("amplitude", args.amplitude), ("excitation_s", args.excitation),
                            ("decay_s", args.decay)) if v is not None}
    try:
        options = ExperimentOptions(seed=seed, **kw)
    except ParameterError as err:
        flag = {"amplitude": "--amplitude", "excitation_s": "--excitation", "decay_s": "--decay"}.get(err.name,
                                                                                                      err.name)
        raise ParameterError(flag, err.value, err.limit) from None
    sensors = {**(sensor_preset(args.sensors) if args.sensors else {}), "seed": seed}
    plant = load_robot(args.robot, {"sensors": sensors})
    # the controller side: the nominal data, with the plant's sensor data sheet (a lab knows its sensors)
    nominal = load_robot(args.nominal, {"sensors": robot_to_dict(plant)["sensors"]})
    record = {"robot": args.robot, "nominal": args.nominal, "sensors": args.sensors or "robot's own", "seed": seed,
              "amplitude_n": options.amplitude, "excitation_s": options.excitation_s, "decay_s": options.decay_s}
    try:
        recording = run_experiment(plant, options)
        if args.recording is not None:
            recording.save(args.recording)
        cal = identify(recording, nominal, options)
    except CalibrationError as err:
        record.update(status="refused", error=str(err))
        if args.json:
            emit_json(record)
        print(f"lambda-exu calibrate: calibration refused: {err}", file=sys.stderr)
        return 1
    table = cal.overrides()
    header = ("The controller's model identified by `lambda-exu calibrate` (sensor data only); use with\n"
              "`lambda-exu run/study --model`. Identified (value +- standard deviation):\n"
              + "\n".join(f"  {key} = {cal.values[key]:.6g} +- {cal.std[key]:.3g}" for key, *_ in _ROWS)
              + f"\nfit residual: gauges {cal.residual['gauges'] * 100:.3g} % of their rms, encoders "
                f"{cal.residual['encoders'] * 100:.3g} %\n"
              + f"experiment: amplitude {options.amplitude:g} N, excitation {options.excitation_s:g} s, "
                f"decay {options.decay_s:g} s, seed {seed}, sensors {record['sensors']}")
    write_model_toml(out, table, header)
    record.update(status="ok", out=str(out), **cal.to_dict())
    if args.json:
        emit_json(record)
    else:
        for key, label, unit, scale in _ROWS:
            v, s, n = cal.values[key] * scale, cal.std[key] * scale, cal.nominal[key] * scale
            change = (cal.values[key] / cal.nominal[key] - 1) * 100 if cal.nominal[key] else math.nan
            print(f"{label:20s} {v:12.6g} +- {s:9.3g} {unit:6s} (nominal {n:.6g}, {change:+.2f} %)")
        print(f"fit residual: gauges {cal.residual['gauges'] * 100:.3g} % of their rms, encoders "
              f"{cal.residual['encoders'] * 100:.3g} % ({cal.evaluations} model simulations)")
        print(f"model: {out}")
    return 0
