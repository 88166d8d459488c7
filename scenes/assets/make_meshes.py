#!/usr/bin/env python3
"""Generate the closed obstacle meshes used by rankine scenes.

Usage:  python3 scenes/assets/make_meshes.py scenes/assets

Standard library only (Python 3.11). Writes Wavefront OBJ files that hold only
`# comment`, `v x y z` and `f a b c` lines (1-based indices, counter-clockwise
winding seen from outside = outward normals). Units are metres and +Z is up.
Each file is re-read from disk and checked (see `verify`); the script exits
with status 1 if any check fails.

Meshes
------
propeller.obj
    Axis +Z, hub centre at the origin. FOUR DISJOINT CLOSED SHELLS in one file
    (no boolean union is computed): shell 1 = hub, shells 2-4 = blades.
    The shells interpenetrate: each blade root (r = 0.025 m) sits inside the hub
    (r = 0.03 m), except that the pitched root corners reach r ~= 0.0367 m, so a
    small part of each root end face lies outside the hub surface.
    Because the shells overlap, a plain ray-parity test over ALL triangles is
    wrong inside the overlap (two crossings = "outside"); test per shell and OR
    the results, or use a winding number with the rule "inside if winding >= 1".
    Likewise discard surface samples of one shell that lie inside another shell.
    Hub: closed cylinder, radius 0.03 m, z in [-0.03, 0.03], 32 segments,
    caps split into rings (no long fan triangles).
    Blades: flat slabs at azimuth 0, 120, 240 degrees; radial span
    r = 0.025 .. 0.145 m, chord 0.05 m, thickness 0.02 m, each rotated by a
    constant 25 degree pitch about its own radial centre line (no spanwise twist).
    Pitch sense: turning the propeller CLOCKWISE seen from above (angular
    velocity -Z) pushes water DOWN (-Z) and the reaction thrust on the propeller
    is up (+Z). The leading edge (the chord edge that advances when turning
    clockwise) is the upper one. Counter-clockwise rotation pumps water up.
funnel.obj
    Solid of revolution about +Z, 128 segments around. Inner (wetted) surface:
    cone from r = 0.20 m at z = 0.35 m down to r = 0.03 m at z = 0.12 m, then a
    cylindrical spout r = 0.03 m from z = 0.12 m down to z = 0.0. The outer
    surface is the inner profile offset by 0.02 m ALONG THE PROFILE NORMAL
    (true wall thickness 0.02 m everywhere; the two offset lines are mitred at
    the cone/spout kink). Both rims are square cut, i.e. perpendicular to the
    wall: the bottom rim is the flat annulus z = 0, r in [0.03, 0.05]; the top
    rim is a narrow conical annulus from the inner lip (r = 0.20, z = 0.35) to
    the outer lip (r ~= 0.2161, z ~= 0.3381). Opening at the top (z = 0.35,
    radius 0.20), spout outlet at the bottom (z = 0, radius 0.03).
    Topologically a torus (genus 1).
cube_test.obj
    Cube of side 0.2 m centred at (0, 0, 0.1) (z from 0 to 0.2), each face a
    4 x 4 grid of quads split into 2 triangles. Exact volume 0.008 m^3.
torus_test.obj
    Torus about Z centred at the origin, major radius 0.15 m, minor radius
    0.05 m, 96 x 32 segments. Vertices lie on the exact torus, so the faceted
    volume is slightly below 2 pi^2 R r^2 = 7.4022e-3 m^3.
half_cylinder.obj
    Semicircular pillar extruded along +Y, for flow along +X past it. Cross
    section in the XZ plane: the half disk with centre (x, z) = (0, 0.06),
    radius 0.06 m, x <= 0, i.e. the round side faces -X (upstream) and the flat
    face x = 0 (z from 0 to 0.12) faces +X (downstream); the bottom edge of the
    flat face and the lowest arc point touch z = 0. Extruded from y = -0.03 to
    y = 0.09 (0.03 m beyond both walls of a 0.06 m thin channel, so it cuts
    through them). Arc 64 segments, 0.01 m rows along Y, end caps split into
    half rings at r = 0.02, 0.04 m (no long fan triangles). Exact volume
    pi r^2 / 2 * 0.12 = 6.7858e-4 m^3 (faceted volume slightly less).

Faceting: all vertices lie on the exact surfaces; chordal faceting makes
curved walls at most 0.02 * (1 - cos(pi/128)) ~= 6e-6 m thinner between vertices.
"""

import math
import os
import sys

GENERATOR = "scenes/assets/make_meshes.py"


# ---------------------------------------------------------------------------
# small vector helpers
# ---------------------------------------------------------------------------

def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    return math.sqrt(dot(a, a))


def unit(a):
    n = norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


# ---------------------------------------------------------------------------
# mesh builders; a mesh is (vertices, triangles) with 0-based indices
# ---------------------------------------------------------------------------

def subdivide_polyline(points, max_len, closed):
    """Insert points so no segment is longer than max_len. Keeps the corners."""
    out = []
    n = len(points)
    segs = n if closed else n - 1
    for i in range(segs):
        a, b = points[i], points[(i + 1) % n]
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        k = max(1, math.ceil(length / max_len - 1e-9))
        for j in range(k):
            t = j / k
            out.append((a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t))
    if not closed:
        out.append(points[-1])
    return out


def revolve(profile, segments, closed):
    """Revolve an (r, z) profile about the Z axis.

    The profile must run counter-clockwise in the (r, z) half plane (r to the
    right, z up), so that e_theta x tangent points out of the solid. If
    `closed` is False the profile must start and end on the axis (r == 0);
    those end points become single pole vertices.
    """
    verts = []
    rings = []  # per profile point: list of vertex indices (len 1 on the axis)
    for r, z in profile:
        if abs(r) < 1e-12:
            rings.append([len(verts)] * segments)
            verts.append((0.0, 0.0, z))
        else:
            ring = []
            for j in range(segments):
                th = 2.0 * math.pi * j / segments
                ring.append(len(verts))
                verts.append((r * math.cos(th), r * math.sin(th), z))
            rings.append(ring)
    tris = []
    n = len(profile)
    count = n if closed else n - 1
    for i in range(count):
        a_ring, b_ring = rings[i], rings[(i + 1) % n]
        a_pole = len(set(a_ring)) == 1
        b_pole = len(set(b_ring)) == 1
        for j in range(segments):
            j1 = (j + 1) % segments
            p00, p01 = a_ring[j], a_ring[j1]  # current profile point, theta j / j+1
            p10, p11 = b_ring[j], b_ring[j1]  # next profile point
            # quad p00 -> p01 -> p11 -> p10 is outward (theta first, then profile)
            if not a_pole:
                tris.append((p00, p01, p11))
            if not b_pole:
                tris.append((p00, p11, p10))
    return verts, tris


def box_grid(n, mapping):
    """Closed box surface on the integer lattice [0,n0]x[0,n1]x[0,n2].

    `mapping(i, j, k)` gives the 3D position of a lattice point; it must be an
    orientation-preserving (right-handed) map for the normals to be outward.
    """
    index = {}
    verts = []

    def vid(p):
        if p not in index:
            index[p] = len(verts)
            verts.append(mapping(*p))
        return index[p]

    tris = []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3  # e_b x e_c = e_a
        for side in (0, n[a]):
            for u in range(n[b]):
                for v in range(n[c]):
                    def lat(du, dv):
                        p = [0, 0, 0]
                        p[a], p[b], p[c] = side, u + du, v + dv
                        return vid(tuple(p))
                    q = [lat(0, 0), lat(1, 0), lat(1, 1), lat(0, 1)]
                    if side == 0:  # normal -e_a: reverse the winding
                        q.reverse()
                    tris.append((q[0], q[1], q[2]))
                    tris.append((q[0], q[2], q[3]))
    return verts, tris


def merge(shells):
    """Concatenate shells; returns (verts, tris, [(first_tri, last_tri_exclusive)])."""
    verts, tris, ranges = [], [], []
    for sv, st in shells:
        off = len(verts)
        verts.extend(sv)
        start = len(tris)
        tris.extend((a + off, b + off, c + off) for a, b, c in st)
        ranges.append((start, len(tris)))
    return verts, tris, ranges


# ---------------------------------------------------------------------------
# the meshes
# ---------------------------------------------------------------------------

HUB_R, HUB_H = 0.03, 0.06
BLADE_R0, BLADE_R1 = 0.025, 0.145
BLADE_CHORD, BLADE_THICK = 0.05, 0.02
BLADE_PITCH_DEG = 25.0


def make_hub():
    zb, zt = -HUB_H / 2, HUB_H / 2
    profile = [(0.0, zb), (0.01, zb), (0.02, zb)]           # bottom cap rings
    profile += [(HUB_R, zb + HUB_H * k / 6) for k in range(6)]  # side, 0.01 m rows
    profile += [(HUB_R, zt), (0.02, zt), (0.01, zt), (0.0, zt)]  # top cap rings
    return revolve(profile, 32, closed=False)


def make_blade(azimuth_deg):
    phi = math.radians(azimuth_deg)
    e_s = (math.cos(phi), math.sin(phi), 0.0)   # radial
    e_c = (-math.sin(phi), math.cos(phi), 0.0)  # tangential, counter-clockwise
    e_t = (0.0, 0.0, 1.0)
    # Pitch: rotate the (chord, thickness) frame by alpha about +e_s. With
    # alpha = -25 deg the chord edge at -e_c (the edge that leads when the
    # propeller turns clockwise seen from above) is raised, so clockwise
    # rotation drives water down.
    alpha = -math.radians(BLADE_PITCH_DEG)
    ca, sa = math.cos(alpha), math.sin(alpha)
    c_dir = add(scale(e_c, ca), scale(e_t, sa))
    t_dir = add(scale(e_c, -sa), scale(e_t, ca))
    ns, nc, nt = 12, 5, 2  # 0.01 m lattice steps

    def mapping(i, j, k):
        s = BLADE_R0 + (BLADE_R1 - BLADE_R0) * i / ns
        c = -BLADE_CHORD / 2 + BLADE_CHORD * j / nc
        t = -BLADE_THICK / 2 + BLADE_THICK * k / nt
        return add(add(scale(e_s, s), scale(c_dir, c)), scale(t_dir, t))

    return box_grid((ns, nc, nt), mapping)


def make_propeller():
    shells = [("hub", make_hub())]
    for k, az in enumerate((0.0, 120.0, 240.0)):
        shells.append((f"blade{k + 1} (azimuth {az:.0f} deg)", make_blade(az)))
    return shells


FUNNEL_SEGMENTS = 128
WALL = 0.02


def funnel_profile():
    top = (0.20, 0.35)
    kink = (0.03, 0.12)
    bottom = (0.03, 0.0)
    # unit outward normal of the inner cone line, pointing into the wall
    # (away from the axis and downwards)
    dr, dz = kink[0] - top[0], kink[1] - top[1]
    L = math.hypot(dr, dz)
    tr, tz = dr / L, dz / L              # tangent, top -> kink (down and in)
    nr, nz = -tz, tr                     # rotate: (0.804, -0.594) into the wall
    assert nr > 0 and nz < 0
    outer_top = (top[0] + WALL * nr, top[1] + WALL * nz)
    # outer cone line: outer_top + s * (tr, tz); meets outer spout r = 0.03 + WALL
    r_out = kink[0] + WALL
    s = (r_out - outer_top[0]) / tr
    outer_kink = (r_out, outer_top[1] + s * tz)
    outer_bottom = (r_out, 0.0)
    # counter-clockwise in (r, z): down the inner side, out along the bottom
    # rim, up the outer side, back across the square-cut top rim
    corners = [top, kink, bottom, outer_bottom, outer_kink, outer_top]
    area2 = sum(corners[i][0] * corners[(i + 1) % 6][1] - corners[(i + 1) % 6][0] * corners[i][1]
                for i in range(6))
    assert area2 > 0, "funnel profile must be counter-clockwise"
    return subdivide_polyline(corners, 0.015, closed=True), corners


def make_funnel():
    profile, _ = funnel_profile()
    return revolve(profile, FUNNEL_SEGMENTS, closed=True)


def make_cube():
    side, n = 0.2, 4
    return box_grid((n, n, n), lambda i, j, k: (-side / 2 + side * i / n,
                                                -side / 2 + side * j / n,
                                                side * k / n))


TORUS_R, TORUS_r = 0.15, 0.05


def make_torus():
    m = 32
    profile = [(TORUS_R + TORUS_r * math.cos(2 * math.pi * k / m),
                TORUS_r * math.sin(2 * math.pi * k / m)) for k in range(m)]
    return revolve(profile, 96, closed=True)


HALF_CYL_R = 0.06
HALF_CYL_CENTRE_Z = 0.06
HALF_CYL_Y0, HALF_CYL_Y1 = -0.03, 0.09
HALF_CYL_ARC = 64


def make_half_cylinder():
    r, zc = HALF_CYL_R, HALF_CYL_CENTRE_Z
    na, nk, ny = HALF_CYL_ARC, 3, 12  # arc segments, cap rings, 0.01 m rows along Y
    index = {}
    verts = []

    def vid(k, j, iy):
        """Vertex on ring k (radius k r / nk), arc angle index j, Y row iy."""
        if k == 0:
            j = 0  # centre line: one vertex per row
        key = (k, j, iy)
        if key not in index:
            rho = r * k / nk
            th = math.pi / 2 + math.pi * j / na  # 90 deg (top) .. 270 deg (bottom)
            x = 0.0 if j in (0, na) else rho * math.cos(th)  # flat face exactly x = 0
            z = zc + rho * (1.0 if j == 0 else -1.0 if j == na else math.sin(th))
            y = HALF_CYL_Y0 + (HALF_CYL_Y1 - HALF_CYL_Y0) * iy / ny
            index[key] = len(verts)
            verts.append((x, y, z))
        return index[key]

    # cross-section outline, counter-clockwise in the (x right, z up) plane:
    # the arc from the top (0, 0.12) over -X to the bottom (0, 0), then up the
    # flat face x = 0 through the centre (0, 0.06)
    outline = [(nk, j) for j in range(na + 1)]
    outline += [(k, na) for k in range(nk - 1, 0, -1)] + [(0, 0)]
    outline += [(k, 0) for k in range(1, nk)]
    tris = []
    # side walls: for an outline edge a -> b (counter-clockwise in x, z) the quad
    # a(y0) -> a(y1) -> b(y1) -> b(y0) has normal e_y x (b - a), pointing out
    for i in range(len(outline)):
        a, b = outline[i], outline[(i + 1) % len(outline)]
        for iy in range(ny):
            q = [vid(*a, iy), vid(*a, iy + 1), vid(*b, iy + 1), vid(*b, iy)]
            tris.append((q[0], q[1], q[2]))
            tris.append((q[0], q[2], q[3]))
    # end caps: half rings. A triangle counter-clockwise in (x, z) has normal -Y,
    # right for the y0 cap; the y1 cap is reversed.
    for iy, flip in ((0, False), (ny, True)):
        for k in range(nk):
            for j in range(na):
                p00, p01 = vid(k, j, iy), vid(k, j + 1, iy)          # inner ring
                p10, p11 = vid(k + 1, j, iy), vid(k + 1, j + 1, iy)  # outer ring
                cap = [(p00, p10, p11)]
                if k > 0:  # ring 0 is the centre (pole)
                    cap.append((p00, p11, p01))
                for t in cap:
                    tris.append((t[0], t[2], t[1]) if flip else t)
    return verts, tris


# ---------------------------------------------------------------------------
# OBJ I/O
# ---------------------------------------------------------------------------

def fmt(x):
    s = f"{x:.7f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def write_obj(path, header, verts, tris):
    with open(path, "w", encoding="ascii", newline="\n") as f:
        for line in header:
            f.write(f"# {line}\n")
        for v in verts:
            f.write(f"v {fmt(v[0])} {fmt(v[1])} {fmt(v[2])}\n")
        for a, b, c in tris:
            f.write(f"f {a + 1} {b + 1} {c + 1}\n")


def read_obj(path):
    verts, tris = [], []
    with open(path, encoding="ascii") as f:
        for line in f:
            parts = line.split()
            if not parts or parts[0].startswith("#"):
                continue
            if parts[0] == "v":
                verts.append(tuple(float(x) for x in parts[1:4]))
            elif parts[0] == "f":
                idx = [int(p.split("/")[0]) - 1 for p in parts[1:]]
                if len(idx) != 3:
                    raise ValueError(f"{path}: non-triangle face {line!r}")
                tris.append(tuple(idx))
            else:
                raise ValueError(f"{path}: unexpected line {line!r}")
    return verts, tris


# ---------------------------------------------------------------------------
# verification
# ---------------------------------------------------------------------------

def components(ntri, tris):
    """Connected components of triangles sharing a vertex (union-find)."""
    parent = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b, c in tris:
        ra, rb, rc = find(a), find(b), find(c)
        parent[rb] = ra
        parent[find(rc)] = ra
    groups = {}
    for t, (a, _, _) in enumerate(tris):
        groups.setdefault(find(a), []).append(t)
    return sorted(groups.values(), key=lambda g: g[0])


def ray_hits(origin, direction, tri_pts, skip):
    """Distances along the ray to all triangle hits (Moller-Trumbore)."""
    hits = []
    for t, (p0, p1, p2) in enumerate(tri_pts):
        if t == skip:
            continue
        e1, e2 = sub(p1, p0), sub(p2, p0)
        h = cross(direction, e2)
        det = dot(e1, h)
        if abs(det) < 1e-18:
            continue
        inv = 1.0 / det
        s = sub(origin, p0)
        u = dot(s, h) * inv
        if u < 0.0 or u > 1.0:
            continue
        q = cross(s, e1)
        v = dot(direction, q) * inv
        if v < 0.0 or u + v > 1.0:
            continue
        d = dot(e2, q) * inv
        if d > 1e-12:
            hits.append(d)
    return hits


def check_shell(name, verts, tris, min_thickness, problems):
    """Checks one closed shell; returns a stats dict. Appends failures to problems."""
    def fail(msg):
        problems.append(f"{name}: {msg}")

    used = sorted({i for t in tris for i in t})
    # 1. directed edges: each must occur once and its reverse once
    directed = {}
    for t, (a, b, c) in enumerate(tris):
        if len({a, b, c}) < 3:
            fail(f"triangle {t} repeats a vertex")
        for e in ((a, b), (b, c), (c, a)):
            directed[e] = directed.get(e, 0) + 1
    bad_dup = [e for e, k in directed.items() if k != 1]
    bad_open = [e for e in directed if (e[1], e[0]) not in directed]
    if bad_dup:
        fail(f"{len(bad_dup)} directed edges used more than once (non-manifold or flipped)")
    if bad_open:
        fail(f"{len(bad_open)} edges without an opposite half-edge (boundary/crack)")
    n_edges = len(directed) // 2
    # 2. vertex manifoldness: the triangles around each vertex form one fan
    around = {}
    for a, b, c in tris:
        around.setdefault(a, {})[b] = c
        around.setdefault(b, {})[c] = a
        around.setdefault(c, {})[a] = b
    for v, nxt in around.items():
        start = next(iter(nxt))
        cur, steps = start, 0
        while True:
            cur = nxt.get(cur)
            steps += 1
            if cur is None or cur == start or steps > len(nxt):
                break
        if cur != start or steps != len(nxt):
            fail(f"vertex {v} is not a manifold vertex")
            break
    # 3. coincident vertices (would hide cracks behind index-based checks)
    seen = {}
    for i in used:
        key = tuple(round(x, 7) for x in verts[i])
        if key in seen:
            fail(f"vertices {seen[key]} and {i} coincide")
            break
        seen[key] = i
    # 4. areas, volume, edge lengths
    tri_pts = [(verts[a], verts[b], verts[c]) for a, b, c in tris]
    vol6 = 0.0
    min_area, max_edge = float("inf"), 0.0
    normals = []
    for p0, p1, p2 in tri_pts:
        cr = cross(sub(p1, p0), sub(p2, p0))
        area = 0.5 * norm(cr)
        min_area = min(min_area, area)
        max_edge = max(max_edge, norm(sub(p1, p0)), norm(sub(p2, p1)), norm(sub(p0, p2)))
        vol6 += dot(p0, cross(p1, p2))
        normals.append(unit(cr) if area > 0 else (0.0, 0.0, 0.0))
    volume = vol6 / 6.0
    if min_area <= 1e-10:
        fail(f"degenerate triangle (min area {min_area:.3e} m^2)")
    if volume <= 0:
        fail(f"signed volume {volume:.6e} is not positive")
    euler = len(used) - n_edges + len(tris)
    genus = (2 - euler) / 2
    # 5. ray tests on a sample of triangles: parity inside/outside just off the
    #    centroid, and the distance through the solid along the inward normal.
    step = max(1, len(tris) // 150)
    min_through = float("inf")
    wobble = unit((0.1234567, 0.2345678, 0.9012345))  # avoid grazing edges
    for t in range(0, len(tris), step):
        p0, p1, p2 = tri_pts[t]
        cen = scale(add(add(p0, p1), p2), 1.0 / 3.0)
        n = normals[t]
        inside_pt = sub(cen, scale(n, 1e-5))
        outside_pt = add(cen, scale(n, 1e-5))
        if len(ray_hits(inside_pt, wobble, tri_pts, -1)) % 2 != 1:
            fail(f"parity test says the point just inside triangle {t} is outside")
            break
        if len(ray_hits(outside_pt, wobble, tri_pts, -1)) % 2 != 0:
            fail(f"parity test says the point just outside triangle {t} is inside")
            break
        through = ray_hits(cen, scale(n, -1.0), tri_pts, t)
        if through:
            min_through = min(min_through, min(through))
    if min_through < min_thickness:
        fail(f"solid only {min_through:.5f} m thick along an inward normal")
    xs = [verts[i][0] for i in used]
    ys = [verts[i][1] for i in used]
    zs = [verts[i][2] for i in used]
    return {
        "verts": len(used), "tris": len(tris), "volume": volume,
        "bbox": ((min(xs), min(ys), min(zs)), (max(xs), max(ys), max(zs))),
        "min_area": min_area, "max_edge": max_edge, "genus": genus,
        "min_through": min_through, "tri_pts": tri_pts, "normals": normals,
    }


def clockwise_pump_z(stats):
    """z component of the push a shell gives the water when spun clockwise
    seen from above (omega = -Z): sum over advancing faces of A (n.v) n."""
    omega = (0.0, 0.0, -1.0)
    fz = 0.0
    for (p0, p1, p2), n in zip(stats["tri_pts"], stats["normals"]):
        cen = scale(add(add(p0, p1), p2), 1.0 / 3.0)
        area = 0.5 * norm(cross(sub(p1, p0), sub(p2, p0)))
        vn = dot(cross(omega, cen), n)
        if vn > 0:
            fz += area * vn * n[2]
    return fz


def fmt_bbox(b):
    lo, hi = b
    return ("[" + ", ".join(f"{x:+.4f}" for x in lo) + "] .. ["
            + ", ".join(f"{x:+.4f}" for x in hi) + "]")


# ---------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------

def main(argv):
    if len(argv) != 2:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    out_dir = argv[1]
    os.makedirs(out_dir, exist_ok=True)
    common = [f"generated by {GENERATOR} (python3 {GENERATOR} scenes/assets); do not edit by hand",
              "units: metres; Z up; closed triangle mesh(es), counter-clockwise = outward normals"]

    jobs = []
    # propeller: several shells
    shells = make_propeller()
    verts, tris, ranges = merge([s for _, s in shells])
    hdr = common + [
        "propeller: axis +Z, hub centre (0,0,0); 4 DISJOINT CLOSED SHELLS that interpenetrate",
        "(no boolean union): test inside-ness per shell, or winding number >= 1, not global parity",
        "hub: cylinder r 0.03, z -0.03..0.03; blades at 0/120/240 deg, r 0.025..0.145,",
        "chord 0.05, thickness 0.02, constant 25 deg pitch about the blade's radial axis",
        "spin CLOCKWISE seen from above (omega along -Z) -> pushes water DOWN (-Z), thrust +Z",
    ]
    for (name, _), (a, b) in zip(shells, ranges):
        hdr.append(f"shell {name}: faces {a + 1}..{b}")
    jobs.append(("propeller.obj", hdr, verts, tris, True))

    _, corners = funnel_profile()
    v, t = make_funnel()
    jobs.append(("funnel.obj", common + [
        "funnel: axis +Z, 128 segments; inner cone r 0.20 @ z 0.35 -> r 0.03 @ z 0.12,",
        "inner spout r 0.03 from z 0.12 to z 0; wall 0.02 thick, outer surface offset ALONG THE",
        "PROFILE NORMAL (mitred at the kink); square-cut rims perpendicular to the wall",
        "opening at the top (z 0.35, inner radius 0.20), spout outlet at the bottom (z 0, r 0.03)",
        "profile corners (r, z): " + " ".join(f"({r:.5f},{z:.5f})" for r, z in corners),
    ], v, t, False))
    v, t = make_cube()
    jobs.append(("cube_test.obj", common + [
        "cube_test: side 0.2, centre (0,0,0.1), 4x4 quads (8 triangles) per face; volume 0.008 m^3",
    ], v, t, False))
    v, t = make_torus()
    jobs.append(("torus_test.obj", common + [
        "torus_test: axis Z, centre origin, R 0.15, r 0.05, 96 x 32 segments;",
        f"exact torus volume 2 pi^2 R r^2 = {2 * math.pi ** 2 * TORUS_R * TORUS_r ** 2:.7e} m^3 "
        "(faceted volume slightly less)",
    ], v, t, False))
    v, t = make_half_cylinder()
    jobs.append(("half_cylinder.obj", common + [
        "half_cylinder: semicircular pillar extruded along +Y, y -0.03..0.09; cross-section in XZ",
        "is the half disk centre (x 0, z 0.06), r 0.06, x <= 0: round side faces -X (upstream),",
        "flat face x = 0 (z 0..0.12) faces +X (downstream); bottom touches z = 0; 64 arc segments",
        f"exact volume pi r^2 / 2 * 0.12 = {math.pi * HALF_CYL_R ** 2 / 2 * (HALF_CYL_Y1 - HALF_CYL_Y0):.7e} m^3 "
        "(faceted volume slightly less)",
    ], v, t, False))

    problems = []
    rows = []
    notes = []
    for fname, header, verts, tris, multi in jobs:
        path = os.path.join(out_dir, fname)
        write_obj(path, header, verts, tris)
        size = os.path.getsize(path)
        if size > 1_000_000:
            problems.append(f"{fname}: {size} bytes is over 1 MB")
        # verify what is on disk, as the simulator will read it
        rverts, rtris = read_obj(path)
        if any(not (0 <= i < len(rverts)) for tri in rtris for i in tri):
            problems.append(f"{fname}: face index out of range")
            continue
        comps = components(len(rtris), rtris)
        if not multi and len(comps) != 1:
            problems.append(f"{fname}: expected one shell, found {len(comps)}")
        all_stats = []
        for k, comp in enumerate(comps):
            sub_tris = [rtris[i] for i in comp]
            label = f"{fname}#{k + 1}" if multi else fname
            st = check_shell(label, rverts, sub_tris, WALL - 1e-4, problems)
            all_stats.append(st)
            if multi:
                pz = clockwise_pump_z(st)
                rows.append((f"  shell {k + 1}", st))
                notes.append(f"{label}: genus {st['genus']:.0f}, max edge {st['max_edge']:.4f} m, "
                             f"min area {st['min_area']:.2e} m^2, min thickness "
                             f"{st['min_through']:.4f} m, clockwise-spin push on water z "
                             f"{pz:+.3e} ({'down' if pz < 0 else 'up' if pz > 0 else 'none'})")
                if k > 0 and pz >= 0:
                    problems.append(f"{label}: clockwise spin does not push water down")
        lo = tuple(min(s["bbox"][0][i] for s in all_stats) for i in range(3))
        hi = tuple(max(s["bbox"][1][i] for s in all_stats) for i in range(3))
        total = {"verts": len(rverts), "tris": len(rtris),
                 "volume": sum(s["volume"] for s in all_stats), "bbox": (lo, hi)}
        rows.insert(len(rows) - (len(comps) if multi else 0), (fname, total))
        if not multi:
            st = all_stats[0]
            notes.append(f"{fname}: genus {st['genus']:.0f}, max edge {st['max_edge']:.4f} m, "
                         f"min area {st['min_area']:.2e} m^2, min thickness "
                         f"{st['min_through']:.4f} m, {size} bytes")
        else:
            notes.append(f"{fname}: {len(comps)} shells, {size} bytes; volume column is the sum "
                         "of shell volumes (overlap counted twice)")

    w = max(16, max(len(name) for name, _ in rows))
    print(f"{'file':<{w}} {'vertices':>8} {'triangles':>9} {'volume (m^3)':>13}  bounding box (m)")
    for name, st in rows:
        print(f"{name:<{w}} {st['verts']:>8} {st['tris']:>9} {st['volume']:>13.6e}  "
              f"{fmt_bbox(st['bbox'])}")
    print()
    for n in notes:
        print(n)
    torus_exact = 2 * math.pi ** 2 * TORUS_R * TORUS_r ** 2
    print(f"torus exact volume 2 pi^2 R r^2 = {torus_exact:.6e} m^3")
    half_exact = math.pi * HALF_CYL_R ** 2 / 2 * (HALF_CYL_Y1 - HALF_CYL_Y0)
    print(f"half_cylinder exact volume pi r^2 / 2 * L = {half_exact:.6e} m^3")
    print()
    if problems:
        print("CHECKS FAILED:")
        for p in problems:
            print("  " + p)
        return 1
    print("all checks passed: closed 2-manifold shells, consistent outward orientation, "
          "positive volume, no degenerate triangles, parity tests consistent, "
          "thickness >= 0.02 m (minus faceting)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
