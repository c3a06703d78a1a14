#!/usr/bin/env python3
"""Writes the built-in object URDFs in urdf/objects/ (box, cylinder, screwdriver, stapler, the grasp-point
training objects, the hand tools) and the never-seen trial objects in urdf/unseen/.

Each object's origin is at the centre of its footprint on the table (z = 0 at its bottom), x along
its long axis. Sizes fit a 46 mm jaw opening across the narrow side (the gripper opens to 56 mm).
Run `python3 urdf/generate_objects.py` after editing; a test checks the committed files are current.
"""
import os
import sys

# name: (colour rgba, friction, [(part name, shape, size, xyz, mass)])
#   shape box: size (x, y, z); cylinder: size (radius, length) along z, or along x with "cylinder_x"
OBJECTS = {
    "box": ((0.85, 0.15, 0.1, 1), 1.0, [("body", "box", (0.060, 0.030, 0.040), (0, 0, 0.020), 0.10)]),
    "cylinder": ((0.95, 0.75, 0.1, 1), 1.0, [("body", "cylinder", (0.0175, 0.080), (0, 0, 0.040), 0.12)]),
    "screwdriver": ((0.9, 0.35, 0.05, 1), 1.0, [
        ("handle", "box", (0.090, 0.024, 0.024), (-0.045, 0, 0.012), 0.06),
        ("shaft", "box", (0.100, 0.006, 0.006), (0.050, 0, 0.012), 0.02),
        ("tip", "box", (0.012, 0.008, 0.002), (0.106, 0, 0.012), 0.002)]),
    "stapler": ((0.25, 0.25, 0.28, 1), 1.0, [
        ("base", "box", (0.140, 0.036, 0.012), (0, 0, 0.006), 0.12),
        ("top", "box", (0.130, 0.030, 0.024), (0.004, 0, 0.024), 0.10)]),
    # grasp-point training objects (issue 5: the Baxter project's pencil, thick pencil, eraser, martini glass)
    "pencil": ((0.95, 0.80, 0.15, 1), 1.0, [
        ("body", "box", (0.155, 0.007, 0.007), (0, 0, 0.0035), 0.006),
        ("tip", "box", (0.015, 0.0035, 0.0035), (0.085, 0, 0.0035), 0.0005)]),
    "thick_pencil": ((0.20, 0.70, 0.25, 1), 1.0, [
        ("body", "box", (0.140, 0.012, 0.012), (0, 0, 0.006), 0.015),
        ("tip", "box", (0.014, 0.006, 0.006), (0.077, 0, 0.006), 0.001)]),
    "eraser": ((0.95, 0.95, 0.92, 1), 1.0, [("body", "box", (0.056, 0.022, 0.014), (0, 0, 0.007), 0.02)]),
    # lying on its side: the foot (a disc seen edge-on), the stem, the bowl as five widening steps
    "martini_glass": ((0.85, 0.88, 0.90, 1), 0.8, [
        ("foot", "box", (0.006, 0.060, 0.060), (-0.075, 0, 0.038), 0.04),
        ("stem", "box", (0.070, 0.007, 0.007), (-0.037, 0, 0.038), 0.02)] + [
        (f"bowl{k}", "box", (0.016, w, w), (0.006 + 0.016 * k, 0, 0.038), 0.01)
        for k, w in enumerate((0.016, 0.030, 0.044, 0.058, 0.072))]),
}

def upright(parts, round_=False):
    """The parts of an object lying with its long axis along x, stood on the end at x_min: x becomes z (up),
    y stays y and z becomes x, the bottom at z = 0 (the footprint centred on the origin). round_: each part of
    square cross-section becomes a cylinder of that width (a lathe-turned object, as a glass is, whose lying
    silhouette the boxes give)."""
    x0 = min(xyz[0] - size[0] / 2 for _, shape, size, xyz, _ in parts)
    zc = [xyz[2] for _, _, _, xyz, _ in parts]
    z_mid = (min(zc) + max(zc)) / 2
    out = []
    for name, shape, size, xyz, mass in parts:
        if shape != "box":
            raise ValueError(f"upright() handles boxes only, {name} is a {shape}")
        at = (xyz[2] - z_mid, xyz[1], xyz[0] - x0)
        if round_ and abs(size[1] - size[2]) < 1e-9:
            out.append((name, "cylinder", (size[1] / 2, size[0]), at, mass))
        else:
            out.append((name, "box", (size[2], size[1], size[0]), at, mass))
    return out


# the martini glass standing on its foot (issue 5: a pose of a training object whose footprint is compact); its
# foot, stem and bowl steps are discs, as a glass's are (lying, the boxes above give the same silhouette)
OBJECTS["martini_glass_upright"] = (OBJECTS["martini_glass"][0], OBJECTS["martini_glass"][1], upright(OBJECTS["martini_glass"][2], round_=True))

# Hand tools (issue 6): 7 types in 3 sizes, lying flat, x along the long axis. Parts: (name, shape, size, xyz, mass)
# at the medium size; small and large scale every dimension. TOOL_GRASP_PARTS: the graspable part of each type
# (what a correct grasp must land on).
TOOL_SIZES = {"small": 0.75, "medium": 1.0, "large": 1.3}
METAL = (0.62, 0.62, 0.66, 1)


def _washer_parts(r_out=0.015, r_in=0.007, t=0.003):
    """A flat ring of small square segments around the circle (URDF primitives have no annulus)."""
    import math
    r_mid, w = (r_out + r_in) / 2, r_out - r_in
    k = int(math.ceil(2 * math.pi * r_mid / (w * 0.7)))
    return [(f"ring{i}", "box", (w * 0.8, w * 0.8, t), (r_mid * math.cos(2 * math.pi * i / k), r_mid * math.sin(2 * math.pi * i / k), t / 2), 0.002)
            for i in range(k)]


TOOLS = {
    "brush": ((0.70, 0.45, 0.20, 1), [("handle", "box", (0.110, 0.010, 0.010), (-0.025, 0, 0.005), 0.015),
                                      ("head", "box", (0.050, 0.022, 0.008), (0.055, 0, 0.004), 0.010)], {"handle"}),
    "hex_key": (METAL, [("long", "box", (0.090, 0.006, 0.006), (0, 0, 0.003), 0.015),
                        ("short", "box", (0.006, 0.030, 0.006), (0.042, 0.012, 0.003), 0.005)], {"long"}),
    "open_end_wrench": (METAL, [("shaft", "box", (0.110, 0.012, 0.005), (0, 0, 0.0025), 0.04),
                                ("head_a", "box", (0.024, 0.032, 0.005), (-0.067, 0, 0.0025), 0.02),
                                ("head_b", "box", (0.024, 0.028, 0.005), (0.067, 0, 0.0025), 0.02)], {"shaft"}),
    "combination_wrench": (METAL, [("shaft", "box", (0.120, 0.012, 0.005), (0, 0, 0.0025), 0.04),
                                   ("open_head", "box", (0.024, 0.032, 0.005), (-0.072, 0, 0.0025), 0.02),
                                   ("ring_head", "cylinder", (0.015, 0.006), (0.072, 0, 0.003), 0.02)], {"shaft"}),
    "nail": (METAL, [("shank", "box", (0.075, 0.005, 0.005), (0, 0, 0.0025), 0.006),
                     ("head", "box", (0.002, 0.012, 0.012), (-0.0385, 0, 0.006), 0.002)], {"shank"}),
    "washer": (METAL, None, {"ring"}),
    "screwdriver": ((0.9, 0.35, 0.05, 1), [("handle", "box", (0.090, 0.024, 0.024), (-0.045, 0, 0.012), 0.06),
                                           ("shaft", "box", (0.100, 0.006, 0.006), (0.050, 0, 0.003), 0.02)], {"handle"}),
}


def tool_parts(kind, size):
    colour, parts, _ = TOOLS[kind]
    f = TOOL_SIZES[size]
    if parts is None:
        parts = _washer_parts(0.015 * f, 0.007 * f, 0.003 * f)
        f = 1.0
    return colour, [(n, sh, tuple(v * f for v in sz), tuple(v * f for v in xyz), m * f ** 3) for n, sh, sz, xyz, m in parts]


def tool_grasp_links(kind, size):
    """Link names of the tool's graspable part (the URDF names a part's link `<tool>_<part>`, the first part's
    link is the tool itself)."""
    name = f"tool_{kind}_{size}"
    _, parts = tool_parts(kind, size)
    wanted = TOOLS[kind][2]
    return [name if i == 0 else f"{name}_{p}" for i, (p, *_rest) in enumerate(parts)
            if p in wanted or p.rstrip("0123456789") in wanted]


for _kind in TOOLS:
    for _size in TOOL_SIZES:
        _colour, _parts = tool_parts(_kind, _size)
        OBJECTS[f"tool_{_kind}_{_size}"] = (_colour, 0.8, _parts)


# Objects no Pincer training uses (issue 7's never-seen set), written to urdf/unseen/ so the trial loads them
# by path, as a user's own URDF would be.
UNSEEN = {
    "remote": ((0.55, 0.10, 0.12, 1), 1.0, [("body", "box", (0.150, 0.040, 0.020), (0, 0, 0.010), 0.12),
                                           ("keys", "box", (0.050, 0.022, 0.004), (0.030, 0, 0.022), 0.005)]),
    "mug": ((0.20, 0.55, 0.35, 1), 1.0, [("body", "cylinder", (0.020, 0.070), (0, 0, 0.035), 0.10),
                                        ("handle", "box", (0.022, 0.008, 0.040), (0.029, 0, 0.035), 0.01)]),
    "bracket": ((0.85, 0.85, 0.20, 1), 0.9, [("long", "box", (0.090, 0.016, 0.016), (0, 0, 0.008), 0.04),
                                            ("short", "box", (0.016, 0.050, 0.016), (-0.037, 0.017, 0.008), 0.02)]),
    "glue_stick": ((0.95, 0.95, 0.95, 1), 1.0, [("body", "cylinder", (0.012, 0.075), (0, 0, 0.0375), 0.03),
                                               ("cap", "cylinder", (0.013, 0.020), (0, 0, 0.065), 0.005)]),
}

# Pincer's harder set (issue 20), written to urdf/hard/ and loaded by path: non-convex parts (T, L, U, cross), round
# objects lying on their side, an object wider than the jaws one way only, thin flat parts, convex mesh prisms
# (meshes/*.obj, written beside them), and objects too wide for the 56 mm jaws in every direction
# (HARD_UNGRASPABLE: a trial must end with no_grasp). Sizes are chosen as shapes, not tuned to a result.
def _prism(n, r, h, name, squash=1.0):
    """A convex n-gon prism of circumradius r (m) and height h, its y squashed by `squash`: OBJ text."""
    import math
    ring = [(r * math.cos(2 * math.pi * k / n + math.pi / n), squash * r * math.sin(2 * math.pi * k / n + math.pi / n)) for k in range(n)]
    v = [f"v {x:.6f} {y:.6f} 0" for x, y in ring] + [f"v {x:.6f} {y:.6f} {h:.6f}" for x, y in ring]
    f = ["f " + " ".join(str(k + 1) for k in reversed(range(n))), "f " + " ".join(str(n + k + 1) for k in range(n))]
    f += [f"f {k + 1} {(k + 1) % n + 1} {n + (k + 1) % n + 1} {n + k + 1}" for k in range(n)]
    return f"# {name}: generated by urdf/generate_objects.py\n" + "\n".join(v + f) + "\n"


HARD_MESHES = {
    "hex_prism": _prism(6, 0.021, 0.030, "hex_prism"),           # 36 mm across flats
    "tri_prism": _prism(3, 0.024, 0.025, "tri_prism"),           # a triangle of 42 mm sides
    "oval_puck": _prism(16, 0.040, 0.018, "oval_puck", 0.45),    # 80 x 36 mm, rounded
    "octagon_big": _prism(8, 0.052, 0.020, "octagon_big"),       # 96 mm across flats: too wide
    "tall_hex": _prism(6, 0.020, 0.130, "tall_hex"),             # 35 mm across flats, 130 mm tall
}

HARD = {
    "tee": ((0.85, 0.30, 0.15, 1), 1.0, [("bar", "box", (0.100, 0.020, 0.016), (0, 0.035, 0.008), 0.05),
                                         ("stem", "box", (0.020, 0.070, 0.016), (0, -0.010, 0.008), 0.04)]),
    "ell": ((0.20, 0.65, 0.30, 1), 1.0, [("long", "box", (0.090, 0.018, 0.015), (0, 0, 0.0075), 0.04),
                                         ("short", "box", (0.018, 0.060, 0.015), (-0.036, 0.039, 0.0075), 0.03)]),
    "u_channel": ((0.80, 0.75, 0.20, 1), 1.0, [("base", "box", (0.080, 0.016, 0.014), (0, -0.022, 0.007), 0.03),
                                               ("arm_a", "box", (0.016, 0.044, 0.014), (-0.032, 0.008, 0.007), 0.02),
                                               ("arm_b", "box", (0.016, 0.044, 0.014), (0.032, 0.008, 0.007), 0.02)]),
    "cross": ((0.60, 0.20, 0.55, 1), 1.0, [("a", "box", (0.090, 0.018, 0.012), (0, 0, 0.006), 0.03),
                                           ("b", "box", (0.018, 0.090, 0.012), (0, 0, 0.006), 0.03)]),
    "pen_lying": ((0.10, 0.10, 0.10, 1), 1.0, [("body", "cylinder_x", (0.005, 0.140), (0, 0, 0.005), 0.012)]),
    "rod_lying": ((0.75, 0.55, 0.35, 1), 1.0, [("body", "cylinder_x", (0.013, 0.110), (0, 0, 0.013), 0.08)]),
    "wide_plate": ((0.90, 0.60, 0.10, 1), 1.0, [("body", "box", (0.090, 0.040, 0.012), (0, 0, 0.006), 0.06)]),
    "thin_plate": ((0.85, 0.85, 0.85, 1), 1.0, [("body", "box", (0.070, 0.026, 0.003), (0, 0, 0.0015), 0.01)]),
    "thin_strip": ((0.95, 0.45, 0.45, 1), 1.0, [("body", "box", (0.120, 0.012, 0.002), (0, 0, 0.001), 0.005)]),
    "big_square": ((0.30, 0.75, 0.70, 1), 1.0, [("body", "box", (0.090, 0.085, 0.020), (0, 0, 0.010), 0.15)]),
    "big_disc": ((0.90, 0.20, 0.30, 1), 1.0, [("body", "cylinder", (0.045, 0.015), (0, 0, 0.0075), 0.10)]),
    "hex_prism": ((0.40, 0.80, 0.40, 1), 1.0, [("body", "mesh", "hex_prism", (0, 0, 0), 0.05)]),
    "tri_prism": ((0.95, 0.70, 0.30, 1), 1.0, [("body", "mesh", "tri_prism", (0, 0, 0), 0.04)]),
    "oval_puck": ((0.55, 0.35, 0.25, 1), 1.0, [("body", "mesh", "oval_puck", (0, 0, 0), 0.05)]),
    "octagon_big": ((0.85, 0.85, 0.30, 1), 1.0, [("body", "mesh", "octagon_big", (0, 0, 0), 0.12)]),
    # standing objects of several heights, each at least 10 mm narrower than the open jaws (issue 25)
    "tall_can": ((0.85, 0.25, 0.25, 1), 1.0, [("body", "cylinder", (0.021, 0.120), (0, 0, 0.060), 0.15)]),
    "tall_post": ((0.35, 0.55, 0.85, 1), 1.0, [("body", "cylinder", (0.012, 0.150), (0, 0, 0.075), 0.08)]),
    "tall_block": ((0.70, 0.45, 0.80, 1), 1.0, [("body", "box", (0.044, 0.032, 0.090), (0, 0, 0.045), 0.12)]),
    "mid_block": ((0.95, 0.60, 0.20, 1), 1.0, [("body", "box", (0.030, 0.030, 0.050), (0, 0, 0.025), 0.05)]),
    "tall_hex": ((0.30, 0.80, 0.75, 1), 1.0, [("body", "mesh", "tall_hex", (0, 0, 0), 0.12)]),
}
HARD_TALL = ("tall_can", "tall_post", "tall_block", "mid_block", "tall_hex")
HARD_UNGRASPABLE = ("big_square", "big_disc", "octagon_big")

# widest cross-section a grasp label admits, m: the 46 mm opening the objects were sized and labelled for.
# The simulated gripper now opens to 56 mm (urdf/generate_baxter.py): every labelled region fits with at
# least 5 mm to spare on each side, which is the margin the grasp's position error needs.
GRIPPER_OPEN = 0.046


def footprint_box(parts):
    """(x_min, x_max, y_min, y_max) of the parts seen from above, link frame. parts: [(shape, size, xyz)]."""
    xs, ys = [], []
    for shape, size, xyz in parts:
        r = (size[0], size[0]) if shape == "cylinder" else (size[0] / 2, size[1] / 2)
        xs += [xyz[0] - r[0], xyz[0] + r[0]]
        ys += [xyz[1] - r[1], xyz[1] + r[1]]
    return min(xs), max(xs), min(ys), max(ys)


def grasp_region(parts):
    """Where an object may be grasped (issue 5's ground truth), from its geometry, in its link frame seen from
    above. An elongated footprint (long side >= 1.4 x short side): a band across the long axis, centred on the
    middle of its length, half-width b = min(20 mm, 20 % of the length), over the parts narrower than the open
    gripper: ("band", x_min, x_max, max_width). A compact footprint: the inner 60 % of it about its centre,
    ("disc", cx, cy, radius).
    A pixel of the object is a grasp pixel when the surface point it shows lies in the region. parts:
    [(shape, size, xyz)] with the long axis along x."""
    x0, x1, y0, y1 = footprint_box(parts)
    lx, ly = x1 - x0, y1 - y0
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    b = min(0.020, 0.2 * max(lx, ly))
    if lx >= 1.4 * ly:
        return ("band", cx - b, cx + b, GRIPPER_OPEN)
    return ("disc", cx, cy, 0.3 * min(lx, ly))


def fmt(v):
    return " ".join(f"{x:.6g}" for x in v)


def geom(shape, size):
    if shape == "box":
        return f'<box size="{fmt(size)}"/>'
    if shape == "mesh":
        return f'<mesh filename="meshes/{size}.obj"/>'
    return f'<cylinder radius="{size[0]}" length="{size[1]}"/>'


def origin(shape, xyz):
    """A part's origin; a cylinder_x lies along x (URDF cylinders stand along z)."""
    return f'<origin xyz="{fmt(xyz)}" rpy="0 1.5708 0"/>' if shape == "cylinder_x" else f'<origin xyz="{fmt(xyz)}"/>'


def inertia(shape, size, m):
    if shape == "mesh":  # the hard set's prisms: as a 40 mm cube would have (the mass matters more than this)
        return (m * 0.04 ** 2 / 6,) * 3
    if shape == "cylinder_x":
        r, h = size
        return (m * r * r / 2, m * (3 * r * r + h * h) / 12, m * (3 * r * r + h * h) / 12)
    if shape == "box":
        x, y, z = size
        return (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)
    r, h = size
    return (m * (3 * r * r + h * h) / 12, m * (3 * r * r + h * h) / 12, m * r * r / 2)


def build(name, colour, friction, parts):
    out = ['<?xml version="1.0"?>\n', '<!-- Generated by urdf/generate_objects.py; edit that file, not this one. -->\n',
           f'<robot name="{name}">\n', f'  <material name="{name}_colour"><color rgba="{fmt(colour)}"/></material>\n']
    for i, (part, shape, size, xyz, mass) in enumerate(parts):
        link = name if i == 0 else f"{name}_{part}"
        ixx, iyy, izz = inertia(shape, size, mass)
        g = geom(shape, size)
        out.append(f'  <link name="{link}">\n'
                   f'    <contact><lateral_friction value="{friction}"/><rolling_friction value="0.001"/><spinning_friction value="0.001"/></contact>\n'
                   f'    <inertial><origin xyz="{fmt(xyz)}"/><mass value="{mass}"/>'
                   f'<inertia ixx="{ixx:.4g}" ixy="0" ixz="0" iyy="{iyy:.4g}" iyz="0" izz="{izz:.4g}"/></inertial>\n'
                   f'    <visual>{origin(shape, xyz)}<geometry>{g}</geometry><material name="{name}_colour"/></visual>\n'
                   f'    <collision>{origin(shape, xyz)}<geometry>{g}</geometry></collision>\n  </link>\n')
        if i > 0:
            out.append(f'  <joint name="{link}_joint" type="fixed"><parent link="{name}"/><child link="{link}"/>'
                       f'<origin xyz="0 0 0"/></joint>\n')
    out.append('</robot>\n')
    return "".join(out)


if __name__ == "__main__":
    root = os.path.dirname(os.path.abspath(__file__))
    stale = []
    os.makedirs(os.path.join(root, "unseen"), exist_ok=True)
    os.makedirs(os.path.join(root, "hard", "meshes"), exist_ok=True)
    files = [("objects", n, v) for n, v in OBJECTS.items()] + [("unseen", n, v) for n, v in UNSEEN.items()] + [("hard", n, v) for n, v in HARD.items()]
    texts = [(os.path.join(root, folder, f"{name}.urdf"), build(name, colour, friction, parts)) for folder, name, (colour, friction, parts) in files]
    texts += [(os.path.join(root, "hard", "meshes", f"{name}.obj"), obj) for name, obj in HARD_MESHES.items()]
    texts.append((os.path.join(root, "hard", "ungraspable.txt"),
                  "# hard-set objects too wide for the jaws in every direction: a trial must end with no_grasp\n" + "\n".join(HARD_UNGRASPABLE) + "\n"))
    texts.append((os.path.join(root, "hard", "tall.txt"),
                  "# hard-set objects that stand tall (the @tall group): heights from parallax, grasps below the top\n" + "\n".join(HARD_TALL) + "\n"))
    for path, text in texts:
        if "--check" in sys.argv:
            if not os.path.exists(path) or open(path).read() != text:
                stale.append(path)
        else:
            with open(path, "w") as f:
                f.write(text)
            print(f"wrote {path}")
    if stale:
        sys.exit("stale, run urdf/generate_objects.py: " + ", ".join(stale))
