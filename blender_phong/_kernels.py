"""The compiled kernels of ``backend.NumbaBackend`` (imported only when numba is).

Each mirrors a numpy function of the evaluator operation for operation (see backend's
docstring); numba does not contract a * b + c into a fused multiply-add without fastmath, so
the results are the numpy path's, bit for bit, wherever the order of operations is the same.
"""

import math

import numba
import numpy as np

from .tolerances import (
    DEGENERATE_NORMAL_SQ,
    EDGE_PIXELS,
    LIGHT_AT_POINT,
    PLAIN_SQUARE_HI,
    PLAIN_SQUARE_LO,
    RASTER_EPS,
    ZERO_LENGTH,
)

jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@numba.njit(inline="always")
def _depth(key, persp):
    """edge_functions.key_to_depth of one finite key."""
    return -1.0 / key if persp else key


@numba.njit(inline="always")
def _tie(key, zk, persp, depth_tie):
    """A hit at ``key`` ties in depth with the nearest robust hit ``zk`` (raster._depth_ties)."""
    return _depth(key, persp) <= _depth(zk, persp) + depth_tie


#: What one sweep of :func:`_sweep` does.
_ZBUFFER_AND_BAND, _BAND, _TIES = 0, 1, 2


@jit
def _sweep(stage, coef, ids, i0, j0, bw, bh, width, height, row0, ox, oy, key_lo, key_hi,
           uncertainty, widest, persp, open_edges, depth_tie, zkey, winner,
           n_pix, n_tri, n_key, n_hit, n_open, t_pix, t_tri, t_depth):
    """One sweep over every cell (triangle, pixel of its box) of a strip, in the given order.

    stage _ZBUFFER_AND_BAND: the z-buffer of robust hits (zkey, winner, in place) and the band
        pairs into n_* (sweep order); stage _BAND: the band pairs alone; stage _TIES: the robust
        hits within depth_tie of the final z-buffer into t_* (sweep order), each pixel's
        robust winner left out (raster._depth_ties adds it back where a band hit took its place)
    returns : how many rows the stage found; only as many as the arrays hold are written
        (:func:`raster_strip` sweeps again with room for all: growing arrays inside the loop
        costs 8x)
    """
    count = 0
    room = len(t_pix) if stage == _TIES else len(n_pix)
    for s in range(len(ids)):
        t = ids[s]
        c = coef[t]
        wide = widest[t] > EDGE_PIXELS
        unc = uncertainty[t]
        o0, o1, o2 = open_edges[t, 0], open_edges[t, 1], open_edges[t, 2]
        for r in range(bh[s]):
            jy = j0[s] + r
            y = jy + oy
            base = (height - 1 - row0 - jy) * width
            # tiles.Tiler.tile's plane(k): (c_k x) + (c_k+1 y + c_k+2), in that order
            e0 = c[1] * y + c[2]
            e1 = c[4] * y + c[5]
            e2 = c[7] * y + c[8]
            ek = c[10] * y + c[11]
            for q in range(bw[s]):
                ix = i0[s] + q
                x = ix + ox
                key = c[9] * x + ek
                if not (key >= key_lo and key <= key_hi):
                    continue
                pix = base + ix
                if stage == _TIES and (t == winner[pix]
                                       or not _tie(key, zkey[pix], persp, depth_tie)):
                    continue
                d0 = c[0] * x + e0
                d1 = c[3] * x + e1
                d2 = c[6] * x + e2
                dmin = min(min(d0, d1), d2)
                band = EDGE_PIXELS
                if wide:
                    band = max(EDGE_PIXELS, -unc * key if persp else unc)
                if dmin > band:
                    if stage == _ZBUFFER_AND_BAND:
                        if key <= zkey[pix]:
                            zkey[pix] = key
                            winner[pix] = t
                    elif stage == _TIES:
                        if count < room:
                            t_pix[count] = pix
                            t_tri[count] = t
                            t_depth[count] = _depth(key, persp)
                        count += 1
                elif dmin >= -band and stage != _TIES:
                    if count < room:
                        n_pix[count] = pix
                        n_tri[count] = t
                        n_key[count] = key
                        n_hit[count] = dmin >= -RASTER_EPS
                        n_open[count] = ((d0 <= band) and o0) or ((d1 <= band) and o1) \
                            or ((d2 <= band) and o2)
                    count += 1
    return count


@jit
def raster_strip(coef, ids, i0, j0, bw, bh, width, height, row0, ox, oy, key_lo, key_hi,
                 uncertainty, widest, persp, open_edges, depth_tie, zkey, winner):
    """tiles.Tiler.tile over every triangle of one strip, in the given order: a sweep for the
    z-buffer and the band pairs, then one for the depth ties against the final z-buffer (each
    again with room for all where its first guess of their number was short).

    zkey, winner : (npix,) the strip's z-buffer of robust hits, updated in place
    returns : the band pairs (pixel, triangle, key, hit, open) and the robust hits within
        depth_tie of the final nearest robust hit other than that hit itself (pixel,
        triangle, depth)
    """
    args = (coef, ids, i0, j0, bw, bh, width, height, row0, ox, oy, key_lo, key_hi,
            uncertainty, widest, persp, open_edges, depth_tie, zkey, winner)
    # first guesses: band pairs and depth ties are a few per cent of a strip's pixels
    guess = max(1024, len(zkey) // 4)
    none_i, none_f, none_b = np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.bool_)
    n_pix, n_tri, n_key = np.empty(guess, np.int64), np.empty(guess, np.int64), np.empty(guess)
    n_hit, n_open = np.empty(guess, np.bool_), np.empty(guess, np.bool_)
    nn = _sweep(_ZBUFFER_AND_BAND, *args, n_pix, n_tri, n_key, n_hit, n_open, none_i, none_i,
                none_f)
    if nn > guess:
        n_pix, n_tri, n_key = np.empty(nn, np.int64), np.empty(nn, np.int64), np.empty(nn)
        n_hit, n_open = np.empty(nn, np.bool_), np.empty(nn, np.bool_)
        _sweep(_BAND, *args, n_pix, n_tri, n_key, n_hit, n_open, none_i, none_i, none_f)
    t_pix, t_tri, t_depth = np.empty(guess, np.int64), np.empty(guess, np.int64), np.empty(guess)
    nt = _sweep(_TIES, *args, none_i, none_i, none_f, none_b, none_b, t_pix, t_tri, t_depth)
    if nt > guess:
        t_pix, t_tri, t_depth = np.empty(nt, np.int64), np.empty(nt, np.int64), np.empty(nt)
        _sweep(_TIES, *args, none_i, none_i, none_f, none_b, none_b, t_pix, t_tri, t_depth)
    return (n_pix[:nn], n_tri[:nn], n_key[:nn], n_hit[:nn], n_open[:nn], t_pix[:nt],
            t_tri[:nt], t_depth[:nt])


@jit
def hits(weights, world, tri, pix, width, height, ox, oy):
    """edge_functions.barycentric then edge_functions.mix: (barycentric (k, 3), position (k, 3))."""
    k = len(tri)
    b = np.zeros((k, 3))
    p = np.zeros((k, 3))
    for i in range(k):
        x = (pix[i] % width) + ox
        y = (height - 1 - pix[i] // width) + oy
        c = weights[tri[i]]
        b0 = c[0] * x + c[1] * y + c[2]
        b1 = c[3] * x + c[4] * y + c[5]
        b2 = c[6] * x + c[7] * y + c[8]
        s = b0 + b1 + b2
        b0, b1, b2 = b0 / s, b1 / s, b2 / s
        b[i, 0], b[i, 1], b[i, 2] = b0, b1, b2
        W = world[tri[i]]
        for a in range(3):
            p[i, a] = b0 * W[0, a] + b1 * W[1, a] + b2 * W[2, a]
    return b, p


@numba.njit(inline="always")
def _plain(sq, x, y, z):
    """Not lighting._needs_scaling, for one vector: its square neither overflowed nor
    underflowed (0 only for the zero vector)."""
    if not sq < PLAIN_SQUARE_HI:
        return False
    return sq > PLAIN_SQUARE_LO or (x == 0.0 and y == 0.0 and z == 0.0)


@numba.njit(inline="always")
def _unit(x, y, z):
    """lighting.normalize of one vector (the pre-scaled path only where this vector needs it)."""
    sq = x * x + y * y + z * z
    if _plain(sq, x, y, z):
        inv = 1.0 / math.sqrt(sq) if sq > 0 else 0.0
        return x * inv, y * inv, z * inv
    scale = max(abs(x), max(abs(y), abs(z)))
    if not scale > ZERO_LENGTH:
        return x * 0.0, y * 0.0, z * 0.0
    x, y, z = x / scale, y / scale, z / scale
    inv = 1.0 / math.sqrt(x * x + y * y + z * z)
    return x * inv, y * inv, z * inv


@numba.njit(inline="always")
def _length(x, y, z):
    """lighting.length of one vector."""
    sq = x * x + y * y + z * z
    if _plain(sq, x, y, z):
        return math.sqrt(sq)
    scale = max(abs(x), max(abs(y), abs(z)))
    s = scale if scale > 0 else 1.0
    x, y, z = x / s, y / s, z / s
    return math.sqrt(x * x + y * y + z * z) * scale


@numba.njit(inline="always")
def _formula(px, py, pz, nx, ny, nz, ex, ey, ez, k_a, k_d, k_s, exponent, blinn, sun, spot,
             position, direction, radiance, attenuation, spot_cos, spot_smooth):
    """lighting._shade_chunk at one point (unit n and e, no flips): the nine sums
    (ambient, diffuse, specular) × RGB over the lights, accumulated in light order."""
    n_e = nx * ex + ny * ey + nz * ez
    a0 = a1 = a2 = d0 = d1 = d2 = s0 = s1 = s2 = 0.0
    for l in range(len(sun)):
        weight = 1.0
        if sun[l]:
            Lx, Ly, Lz = direction[l, 0], direction[l, 1], direction[l, 2]
            ndl = nx * Lx + ny * Ly + nz * Lz
        else:
            tx = position[l, 0] - px
            ty = position[l, 1] - py
            tz = position[l, 2] - pz
            sq = tx * tx + ty * ty + tz * tz
            if _plain(sq, tx, ty, tz):
                dist = math.sqrt(sq)
                inv = 1.0 / dist if sq > 0 else 0.0
                Lx, Ly, Lz = tx * inv, ty * inv, tz * inv
            else:
                dist = _length(tx, ty, tz)
                Lx, Ly, Lz = _unit(tx, ty, tz)
            ndl = 0.0 if dist < LIGHT_AT_POINT else nx * Lx + ny * Ly + nz * Lz
            kc, kl, kq = attenuation[l, 0], attenuation[l, 1], attenuation[l, 2]
            if kl != 0.0 or kq != 0.0 or kc != 1.0:
                weight = 1.0 / (kc + kl * dist + kq * dist * dist)
            if spot[l]:
                edge = (Lx * direction[l, 0] + Ly * direction[l, 1]
                        + Lz * direction[l, 2]) - spot_cos[l]
                cone = 1.0 if edge > 0 else 0.0
                if spot_smooth[l] > 0:
                    x = min(max(edge / spot_smooth[l], 0.0), 1.0)
                    cone = cone * (x * x * (3.0 - 2.0 * x))
                weight = weight * cone
        c0 = radiance[l, 0] * weight
        c1 = radiance[l, 1] * weight
        c2 = radiance[l, 2] * weight
        a0 += c0 * k_a[0]
        a1 += c1 * k_a[1]
        a2 += c2 * k_a[2]
        lit = ndl > 0
        ndl_lit = max(ndl, 0.0)
        d0 += (c0 * k_d[0]) * ndl_lit
        d1 += (c1 * k_d[1]) * ndl_lit
        d2 += (c2 * k_d[2]) * ndl_lit
        if blinn:
            hx, hy, hz = _unit(Lx + ex, Ly + ey, Lz + ez)
            base = nx * hx + ny * hy + nz * hz
        else:
            base = 2.0 * ndl * n_e - (Lx * ex + Ly * ey + Lz * ez)
        base = min(max(base, 0.0), 1.0)
        spec = base ** exponent if lit else 0.0
        s0 += (c0 * k_s[0]) * spec
        s1 += (c1 * k_s[1]) * spec
        s2 += (c2 * k_s[2]) * spec
    return a0, a1, a2, d0, d1, d2, s0, s1, s2


@jit
def phong_pixels(tri, bary, points, corner_normal, face_normal, persp, eye_at, view_axis,
                 k_a, k_d, k_s, exponent, blinn, sun, spot, position, direction, radiance,
                 attenuation, spot_cos, spot_smooth, want_ties, cam, eps, ambient, diffuse,
                 specular, n_out, e_out, tied):
    """hit_vectors.phong_normals then lighting.shade (unit=True, no flips) for one material's
    per-pixel hits: terms into ambient, diffuse, specular (k, 3), shading normals and eye
    vectors into n_out, e_out (k, 3); with want_ties, hit_vectors.terminator_ties into tied
    (k, lights) (cam: the camera's largest coordinate, at least 1; eps: its ulps)."""
    for i in range(len(tri)):
        t = tri[i]
        b0, b1, b2 = bary[i, 0], bary[i, 1], bary[i, 2]
        cn = corner_normal[t]
        nx = b0 * cn[0, 0] + b1 * cn[1, 0] + b2 * cn[2, 0]
        ny = b0 * cn[0, 1] + b1 * cn[1, 1] + b2 * cn[2, 1]
        nz = b0 * cn[0, 2] + b1 * cn[1, 2] + b2 * cn[2, 2]
        fx, fy, fz = face_normal[t, 0], face_normal[t, 1], face_normal[t, 2]
        if nx * nx + ny * ny + nz * nz < DEGENERATE_NORMAL_SQ:       # hit_vectors._fallback
            nx, ny, nz = fx, fy, fz
        else:
            nx, ny, nz = _unit(nx, ny, nz)
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        if persp:
            ex, ey, ez = _unit(eye_at[0] - px, eye_at[1] - py, eye_at[2] - pz)
        else:
            ex, ey, ez = view_axis[0], view_axis[1], view_axis[2]
        if fx * ex + fy * ey + fz * ez < 0:                          # a back face
            nx, ny, nz = -nx, -ny, -nz
        n_out[i, 0], n_out[i, 1], n_out[i, 2] = nx, ny, nz
        e_out[i, 0], e_out[i, 1], e_out[i, 2] = ex, ey, ez
        if want_ties:
            extent = max(abs(px), max(abs(py), abs(pz)))
            n_dot_p = nx * px + ny * py + nz * pz
            for l in range(len(sun)):
                if not sun[l]:
                    lx, ly, lz = position[l, 0], position[l, 1], position[l, 2]
                    height = (nx * lx + ny * ly + nz * lz) - n_dot_p
                    scale = max(extent, max(max(abs(lx), max(abs(ly), abs(lz))), cam))
                    tied[i, l] = abs(height) <= eps * scale
        a0, a1, a2, d0, d1, d2, s0, s1, s2 = _formula(
            px, py, pz, nx, ny, nz, ex, ey, ez, k_a, k_d, k_s, exponent, blinn, sun, spot,
            position, direction, radiance, attenuation, spot_cos, spot_smooth)
        ambient[i, 0], ambient[i, 1], ambient[i, 2] = a0, a1, a2
        diffuse[i, 0], diffuse[i, 1], diffuse[i, 2] = d0, d1, d2
        specular[i, 0], specular[i, 1], specular[i, 2] = s0, s1, s2


@jit
def scatter(at, ambient, diffuse, specular, out_a, out_d, out_s, out_total):
    """backend.Backend.scatter (passes._shade_strip's writes): the terms of hits at flat
    pixels ``at`` into the pass's images, and their sum (ambient + diffuse, then + specular)
    into the colour image."""
    for i in range(len(at)):
        p = at[i]
        for c in range(3):
            out_a[p, c] = ambient[i, c]
            out_d[p, c] = diffuse[i, c]
            out_s[p, c] = specular[i, c]
            out_total[p, c] = (ambient[i, c] + diffuse[i, c]) + specular[i, c]


@jit
def gouraud_mix(corner, bary, amb, dif, spe, out_a, out_d, out_s):
    """shading.shade_hits' Gouraud mix: per pixel b0 x[c, 0] + b1 x[c, 1] + b2 x[c, 2]."""
    for i in range(len(corner)):
        c = corner[i]
        b0, b1, b2 = bary[i, 0], bary[i, 1], bary[i, 2]
        for a in range(3):
            out_a[i, a] = b0 * amb[c, 0, a] + b1 * amb[c, 1, a] + b2 * amb[c, 2, a]
            out_d[i, a] = b0 * dif[c, 0, a] + b1 * dif[c, 1, a] + b2 * dif[c, 2, a]
            out_s[i, a] = b0 * spe[c, 0, a] + b1 * spe[c, 1, a] + b2 * spe[c, 2, a]


@jit
def shade_unit(points, n, e, k_a, k_d, k_s, exponent, blinn, sun, spot, position, direction,
               radiance, attenuation, spot_cos, spot_smooth, ambient, diffuse, specular):
    """lighting._shade_chunk with unit n and e (k, 3), no flips, one material: the terms are
    added into ambient, diffuse, specular (k, 3)."""
    for i in range(len(points)):
        a0, a1, a2, d0, d1, d2, s0, s1, s2 = _formula(
            points[i, 0], points[i, 1], points[i, 2], n[i, 0], n[i, 1], n[i, 2], e[i, 0],
            e[i, 1], e[i, 2], k_a, k_d, k_s, exponent, blinn, sun, spot, position, direction,
            radiance, attenuation, spot_cos, spot_smooth)
        ambient[i, 0] += a0
        ambient[i, 1] += a1
        ambient[i, 2] += a2
        diffuse[i, 0] += d0
        diffuse[i, 1] += d1
        diffuse[i, 2] += d2
        specular[i, 0] += s0
        specular[i, 1] += s1
        specular[i, 2] += s2


@jit
def bounds(cam, persp, ux, u0, uy, v0, near, far, xmin, xmax, ymin, ymax, valid):
    """edge_functions.clipped_boxes per triangle: the screen box of each triangle (m, 3, 3
    camera-space corners) clipped to near ≤ depth ≤ far, into xmin … ymax (m,), and whether
    anything is left (valid (m,)). The same points, the same projections; min and max are
    exact."""
    for m in range(len(cam)):
        lo_x, hi_x, lo_y, hi_y = np.inf, -np.inf, np.inf, -np.inf
        found = False
        for k in range(9):
            if k < 3:
                px, py, pz = cam[m, k, 0], cam[m, k, 1], cam[m, k, 2]
                if not (-pz >= near and -pz <= far):
                    continue
            else:
                plane = near if k < 6 else far
                i = (k - 3) % 3
                j = (i + 1) % 3
                da, db = -cam[m, i, 2], -cam[m, j, 2]
                if not (da - plane) * (db - plane) < 0:
                    continue
                t = (plane - da) / (db - da)
                px = cam[m, i, 0] + t * (cam[m, j, 0] - cam[m, i, 0])
                py = cam[m, i, 1] + t * (cam[m, j, 1] - cam[m, i, 1])
                pz = cam[m, i, 2] + t * (cam[m, j, 2] - cam[m, i, 2])
            if persp:
                d = max(-pz, near * 0.5)
                x = (px / d - u0) / ux
                y = (py / d - v0) / uy
            else:
                x = (px - u0) / ux
                y = (py - v0) / uy
            lo_x, hi_x = min(lo_x, x), max(hi_x, x)
            lo_y, hi_y = min(lo_y, y), max(hi_y, y)
            found = True
        xmin[m], xmax[m], ymin[m], ymax[m], valid[m] = lo_x, hi_x, lo_y, hi_y, found


@jit
def take_rows(lookup, tri, amb, dif, spe, out_a, out_d, out_s):
    """shading.shade_hits' flat gather: x[lookup[tri[i]]] for the three terms."""
    for i in range(len(tri)):
        r = lookup[tri[i]]
        for a in range(3):
            out_a[i, a] = amb[r, a]
            out_d[i, a] = dif[r, a]
            out_s[i, a] = spe[r, a]
