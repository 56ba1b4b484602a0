"""Write the NUC's rig file (/etc/hisc/rig.json) from the repository's default: the NUC's folders, the udev name of
the button, a fresh pairing token; the sensor metadata file it names is copied beside it.

    python3 hardware/nuc/rig_for_nuc.py DEFAULT_RIG OUT_RIG --token TOKEN
"""
import argparse
import json
import shutil
import sys
from pathlib import Path

NUC_SETTINGS = {
    "output_dir": "/var/lib/hisc/captures",
    "control_socket": "/run/hisc/capture.sock",
}
BUTTON_DEVICE = "/dev/input/hisc-button"  # the SYMLINK of 70-hisc-button.rules


def nuc_rig(rig: dict, token: str) -> dict:
    capture = rig.setdefault("capture", {})
    capture.update(NUC_SETTINGS)
    capture.setdefault("http", {})["pairing_token"] = token
    capture.setdefault("button", {})["device"] = BUTTON_DEVICE
    return rig


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("default_rig", type=Path)
    p.add_argument("out_rig", type=Path)
    p.add_argument("--token", required=True, help="the pairing token the phone must present to start or stop")
    args = p.parse_args()
    try:
        rig = json.loads(args.default_rig.read_text())
    except (OSError, json.JSONDecodeError) as e:
        print(f"rig_for_nuc: {args.default_rig}: {e}", file=sys.stderr)
        return 1
    if len(args.token) < 8:
        print("rig_for_nuc: --token: at least 8 characters", file=sys.stderr)
        return 1
    args.out_rig.parent.mkdir(parents=True, exist_ok=True)
    metadata = rig.get("ouster_metadata")
    if metadata:
        shutil.copy(args.default_rig.parent / metadata, args.out_rig.parent / Path(metadata).name)
    args.out_rig.write_text(json.dumps(nuc_rig(rig, args.token), indent=2) + "\n")
    args.out_rig.chmod(0o640)
    return 0


if __name__ == "__main__":
    sys.exit(main())
