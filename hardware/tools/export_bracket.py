"""Render the helmet bracket to STL with OpenSCAD, read the LiDAR mount it implies, draw it, and check or write
the mount in the default rig file.

    .venv/bin/python hardware/tools/export_bracket.py [-o DIR] [--write-rig] [--check]
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

HARDWARE = Path(__file__).resolve().parents[1]
SCAD = HARDWARE / "bracket" / "helmet_bracket.scad"
RIG = HARDWARE.parent / "common" / "config" / "rig.json"
TOLERANCE_MM = 0.5


def render_stl(scad: Path, stl: Path) -> dict:
    """Run OpenSCAD; return the MOUNT it echoes (mm and degrees)."""
    if shutil.which("openscad") is None:
        raise SystemExit("export_bracket: openscad is not installed (scripts/setup installs it)")
    run = subprocess.run(["openscad", "-o", str(stl), str(scad)], capture_output=True, text=True, timeout=300)
    if run.returncode != 0 or not stl.exists():
        raise SystemExit(f"export_bracket: {scad}: OpenSCAD failed: {run.stderr.strip().splitlines()[-1:]}")
    found = re.search(r'ECHO: "MOUNT (\{.*\})"', run.stderr)
    if not found:
        raise SystemExit(f"export_bracket: {scad}: no MOUNT echo in OpenSCAD's output")
    return json.loads(found.group(1))


def read_ascii_stl(stl: Path) -> np.ndarray:
    """Triangles (T, 3, 3) of an ASCII STL as OpenSCAD writes it."""
    vertices = [tuple(map(float, line.split()[1:4])) for line in stl.read_text().splitlines()
                if line.strip().startswith("vertex")]
    if not vertices or len(vertices) % 3:
        raise SystemExit(f"export_bracket: {stl}: not an ASCII STL with whole triangles")
    return np.asarray(vertices).reshape(-1, 3, 3)


def rig_mount(mount_mm: dict) -> dict:
    """The rig file's lidar_mount (metres) from the CAD's echo (mm)."""
    return {"above_head_joint_m": round(mount_mm["above_head_joint_mm"] / 1000.0, 4),
            "forward_of_head_joint_m": round(mount_mm["forward_of_head_joint_mm"] / 1000.0, 4),
            "tilt_down_deg": float(mount_mm["tilt_down_deg"])}


def mount_mismatches(mount_mm: dict, rig: dict) -> list[str]:
    """What differs between the CAD and the rig file, beyond the tolerance."""
    have = rig["lidar_mount"]
    out = []
    for key_mm, key_m in (("above_head_joint_mm", "above_head_joint_m"), ("forward_of_head_joint_mm", "forward_of_head_joint_m")):
        if abs(mount_mm[key_mm] - 1000.0 * have[key_m]) > TOLERANCE_MM:
            out.append(f"{key_m}: CAD {mount_mm[key_mm] / 1000.0:.4f} m, rig file {have[key_m]} m")
    if abs(mount_mm.get("left_of_head_joint_mm", 0.0)) > TOLERANCE_MM:
        out.append(f"the CAD puts the sensor {mount_mm['left_of_head_joint_mm']:.1f} mm off the midline")
    if abs(mount_mm["tilt_down_deg"] - have["tilt_down_deg"]) > 1e-6:
        out.append(f"tilt_down_deg: CAD {mount_mm['tilt_down_deg']}, rig file {have['tilt_down_deg']}")
    return out


def draw(triangles: np.ndarray, mount_mm: dict, png: Path) -> None:
    """Two views of the bracket (side and oblique) with the sensor origin and its tilted spin axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    origin = np.array([0.0, mount_mm["forward_of_head_joint_mm"], mount_mm["above_head_joint_mm"]])
    tilt = np.radians(mount_mm["tilt_down_deg"])
    axis = np.array([0.0, np.sin(tilt), np.cos(tilt)]) * 60.0
    fig = plt.figure(figsize=(10, 5))
    for k, (elev, azim, title) in enumerate(((0, 0, "side (wearer faces right)"), (25, -60, "oblique"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.add_collection3d(Poly3DCollection(triangles, facecolor="#9bb7d4", edgecolor="#33506e", linewidth=0.1))
        ax.scatter(*origin, color="crimson", s=30)
        ax.plot(*np.stack([origin, origin + axis]).T, color="crimson", lw=2, label="sensor spin axis")
        ax.scatter(0, 0, 0, color="black", s=20, label="SMPL head joint")
        ax.set_xlim(-60, 60); ax.set_ylim(-40, 100); ax.set_zlim(0, 300)
        ax.set_box_aspect((120, 140, 300))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x right (mm)"); ax.set_ylabel("y forward (mm)"); ax.set_zlabel("z up (mm)")
        ax.set_title(title)
    fig.axes[0].legend(loc="lower left", fontsize=8)
    fig.suptitle(f"helmet bracket: sensor {mount_mm['above_head_joint_mm']:.1f} mm above and "
                 f"{mount_mm['forward_of_head_joint_mm']:.1f} mm ahead of the head joint, tilted {mount_mm['tilt_down_deg']:g} deg")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", type=Path, default=HARDWARE / "build", help="folder for the STL, mount.json and the picture")
    p.add_argument("--scad", type=Path, default=SCAD)
    p.add_argument("--rig", type=Path, default=RIG, help="rig file to check or write (default common/config/rig.json)")
    p.add_argument("--write-rig", action="store_true", help="write the CAD's mount into the rig file")
    p.add_argument("--check", action="store_true", help="exit 1 when the rig file's mount differs from the CAD")
    p.add_argument("--image", type=Path, help="also draw the bracket into this PNG")
    args = p.parse_args(argv)

    args.output.mkdir(parents=True, exist_ok=True)
    stl = args.output / "helmet_bracket.stl"
    mount_mm = render_stl(args.scad, stl)
    (args.output / "mount.json").write_text(json.dumps(mount_mm, indent=2) + "\n")
    triangles = read_ascii_stl(stl)
    print(f"{stl}: {len(triangles)} triangles; sensor {mount_mm['above_head_joint_mm']:.2f} mm above, "
          f"{mount_mm['forward_of_head_joint_mm']:.2f} mm ahead of the head joint, tilt {mount_mm['tilt_down_deg']} deg")
    if args.image:
        draw(triangles, mount_mm, args.image)
        print(f"wrote {args.image}")
    rig = json.loads(args.rig.read_text())
    if args.write_rig:
        rig["lidar_mount"] = rig_mount(mount_mm)
        # Keep the file's layout: replace only the lidar_mount line.
        text = args.rig.read_text()
        text = re.sub(r'"lidar_mount": \{[^}]*\}', '"lidar_mount": ' + json.dumps(rig["lidar_mount"]), text, count=1)
        args.rig.write_text(text)
        print(f"wrote lidar_mount into {args.rig}")
    problems = mount_mismatches(mount_mm, json.loads(args.rig.read_text()))
    for line in problems:
        print(f"{args.rig}: {line}", file=sys.stderr)
    return 1 if (problems and args.check) else 0


if __name__ == "__main__":
    sys.exit(main())
