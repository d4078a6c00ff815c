"""Writes RL policy + safety filter system files derived from scenarios/<m>_policy.toml
(the policy's pressures go to the filter, the filter's to the plant; filter every 5 ms) into
OUT (default runs/policy_filter_systems/), for scripts/policy_results.sh while the committed
scenarios/<m>_policy_filter.toml (issue 16) are not on this branch. Usage:
    python scripts/policy_filter_systems.py [OUT]
"""
import os
import sys

W = ["fl", "fr", "rl", "rr"]
out = sys.argv[1] if len(sys.argv) > 1 else "runs/policy_filter_systems"
os.makedirs(out, exist_ok=True)
dist = os.path.relpath("dist", out)
for m in ["fmvss126", "jturn", "dlc", "free"]:
    s = open(f"scenarios/{m}_policy.toml").read()
    s = s.replace('"../dist/', f'"{dist}/')
    s = s.replace('order = ["driver", "policy", "plant"]',
                  'order = ["driver", "policy", "safety_filter", "plant"]')
    s = s.replace('"policy.brake_pressure_ai_*"]',
                  '"policy.brake_pressure_ai_*", "safety_filter.brake_pressure_*", '
                  '"safety_filter.intervention", "safety_filter.status"]')
    s = s.replace('[[instance]]\nname = "plant"',
                  f'[[instance]]\nname = "safety_filter"\nfmu = "{dist}/safety_filter.fmu"\n'
                  'every = 5\n\n[[instance]]\nname = "plant"')
    for w in W:
        s = s.replace(f'from = "policy.brake_pressure_ai_{w}"\nto = "plant.brake_pressure_{w}"',
                      f'from = "policy.brake_pressure_ai_{w}"\nto = "safety_filter.brake_pressure_ai_{w}"'
                      f'\n\n[[connection]]\nfrom = "safety_filter.brake_pressure_{w}"\n'
                      f'to = "plant.brake_pressure_{w}"')
    extra = ""
    for sig in ["vx", "vy", "yaw_rate", "ax", "ay"] + [f"wheel_speed_{w}" for w in W]:
        extra += f'\n[[connection]]\nfrom = "plant.{sig}"\nto = "safety_filter.{sig}"\n'
    for sig in ["steering_wheel_angle", "yaw_rate_target"]:
        extra += f'\n[[connection]]\nfrom = "driver.{sig}"\nto = "safety_filter.{sig}"\n'
    i = s.index("# Metrics")
    s = s[:i] + extra + "\n" + s[i:]
    s = s.replace(f'name = "{m}_policy"', f'name = "{m}_policy_filter"', 1)
    open(f"{out}/{m}_policy_filter.toml", "w").write(s)
