"""``hypoid convert``: physical gear-pair data to the model's dimensionless parameters."""
from __future__ import annotations

from hypoid.cli.options import emit_json, finite_float, subcommand


def cmd_convert(args) -> int:
    from hypoid.model.units import PhysicalSystem

    system = PhysicalSystem(ip=args.ip, ig=args.ig, lambda_pm=args.lambda_pm, lambda_gm=args.lambda_gm,
                            kmm=args.kmm, backlash=args.backlash, torque=args.torque,
                            pinion_teeth=args.pinion_teeth, zeta=args.zeta)
    emit_json(system.summary())
    return 0


def register(sub) -> None:
    p = subcommand(sub, "convert", cmd_convert,
                   "physical gear data (SI) to eta, Tp, omega_n, Fs and frequency scales")
    p.add_argument("--ip", type=finite_float, required=True, metavar="KG_M2", help="pinion inertia")
    p.add_argument("--ig", type=finite_float, required=True, metavar="KG_M2", help="gear inertia")
    p.add_argument("--lambda-pm", type=finite_float, required=True, metavar="M", help="pinion mean directional radius")
    p.add_argument("--lambda-gm", type=finite_float, required=True, metavar="M", help="gear mean directional radius")
    p.add_argument("--kmm", type=finite_float, required=True, metavar="N_PER_M", help="mean mesh stiffness")
    p.add_argument("--backlash", type=finite_float, required=True, metavar="M", help="half backlash b")
    p.add_argument("--torque", type=finite_float, required=True, metavar="N_M", help="pinion torque")
    p.add_argument("--pinion-teeth", type=int, required=True, metavar="N")
    p.add_argument("--zeta", type=finite_float, default=0.04)
