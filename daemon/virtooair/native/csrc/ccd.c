/* ik/ccd.py in C: cyclic coordinate descent on an SMPL chain (see that module for the
 * method).  Each function mirrors the Python function of the same name, in the same
 * operation order, so results agree to the last bit (tests/native/test_upper_native.py):
 *
 *   update                ccd._update
 *   wrap                  ccd._wrap
 *   hinge_geometry        ccd._hinge_geometry
 *   reach_range           ccd._reach_range
 *   hinge_step            ccd._hinge_step
 *   world_turn            ccd._world_turn
 *   ball_step             ccd._ball_step
 *   collar_reach_step     ccd._collar_reach_step
 *   straighten            ccd._straighten
 *   max_reach             ccd._max_reach
 *   vt_ccd_run            ccd.solve (after its input conversion)
 *   vt_ccd_forward        chain.forward_scalar
 *   vt_ccd_solve          ccd.solve, on flat double buffers (the ctypes entry point)
 *
 * The chains have at most one hinge (chain.arm: the elbow), which the Python wrapper checks.
 */
#include <string.h>
#include "vt_ccd.h"

static const double TWO_PI = 2.0 * VT_PI;

int vt_ccd_chain_size(void) { return (int)sizeof(vt_chain); }

void vt_ccd_forward(const vt_chain *c, vt_vec bp, vt_quat br, const vt_quat *local, vt_vec *pos, vt_quat *rot) {
    vt_vec p = vt_add(bp, vt_rotate(br, vt_v(c->root_offset)));
    vt_quat g = br;
    pos[0] = p;
    for (int i = 0; i < c->k; i++) {
        g = vt_mul(g, local[i]);
        rot[i] = g;
        p = vt_add(p, vt_rotate(g, vt_v(c->offsets[i])));
        pos[i + 1] = p;
    }
}

static void update(const vt_chain *c, vt_quat br, const vt_quat *local, vt_vec *pos, vt_quat *rot, int i) {
    vt_quat g = i == 0 ? br : rot[i - 1];
    vt_vec p = pos[i];
    for (int j = i; j < c->k; j++) {
        g = vt_mul(g, local[j]);
        rot[j] = g;
        p = vt_add(p, vt_rotate(g, vt_v(c->offsets[j])));
        pos[j + 1] = p;
    }
}

/* Python's float %: the result takes the divisor's sign. */
static double py_mod(double a, double m) {
    double r = fmod(a, m);
    if (r != 0.0) {
        if ((m < 0.0) != (r < 0.0)) r += m;
    } else {
        r = copysign(0.0, m);
    }
    return r;
}

static double wrap(double a) { return py_mod(a + VT_PI, TWO_PI) - VT_PI; }

typedef struct { double c, r, th0, f; } geom_t;

static geom_t hinge_geometry(vt_quat q, vt_vec axis, vt_vec u, vt_vec w_local) {
    vt_vec w = vt_rotate(q, w_local);
    vt_vec a = vt_rotate(q, axis);
    double au = vt_dot(u, a), aw = vt_dot(w, a);
    vt_vec pu = vt_sub(u, vt_scale(a, au));
    vt_vec pw = vt_sub(w, vt_scale(a, aw));
    geom_t g;
    g.r = vt_norm(pu) * vt_norm(pw);
    g.c = vt_dot(u, u) + vt_dot(w, w) + 2.0 * au * aw;
    g.th0 = atan2(vt_dot(vt_cross(pu, pw), a), vt_dot(pu, pw));
    g.f = vt_twist_angle(q, axis);
    return g;
}

static void reach_range(const vt_chain *c, geom_t g, double *lo, double *hi) {
    double lo_t = -g.f, hi_t = c->max_flex - g.f;
    double cands[8];
    int n = 0;
    cands[n++] = lo_t;
    cands[n++] = hi_t;
    double ext[2] = {-g.th0, VT_PI - g.th0};
    for (int e = 0; e < 2; e++) {
        for (int k = -1; k <= 1; k++) {
            double t = ext[e] + (double)k * TWO_PI;
            if (lo_t <= t && t <= hi_t) cands[n++] = t;
        }
    }
    double mn = 0.0, mx = 0.0;
    for (int i = 0; i < n; i++) {
        double d2 = g.c + 2.0 * g.r * cos(cands[i] + g.th0);
        if (i == 0) { mn = d2; mx = d2; }
        else { mn = vt_py_min(mn, d2); mx = vt_py_max(mx, d2); }
    }
    *lo = sqrt(vt_py_max(mn, 0.0));
    *hi = sqrt(vt_py_max(mx, 0.0));
}

static vt_quat hinge_step(const vt_chain *c, vt_quat q, vt_vec axis, geom_t g, double dist, vt_quat gr, vt_vec p,
                          vt_vec e, vt_vec t) {
    int have = 0;
    double theta = 0.0;
    if (g.r >= 1e-12) {
        double cc = (dist * dist - g.c) / (2.0 * g.r);
        if (-1.0 - 1e-12 <= cc && cc <= 1.0 + 1e-12) {
            double ac = acos(vt_py_max(-1.0, vt_py_min(1.0, cc)));
            double x1 = wrap(ac - g.th0), x2 = wrap(-ac - g.th0);
            int ok1 = 0.0 <= g.f + x1 && g.f + x1 <= c->max_flex;
            int ok2 = 0.0 <= g.f + x2 && g.f + x2 <= c->max_flex;
            if (ok1 && ok2) { theta = fabs(x2) < fabs(x1) ? x2 : x1; have = 1; }   /* min(ok, key=abs) */
            else if (ok1) { theta = x1; have = 1; }
            else if (ok2) { theta = x2; have = 1; }
        }
    }
    if (!have) {
        vt_vec n = vt_rotate(gr, axis);
        vt_vec a = vt_sub(e, p), b = vt_sub(t, p);
        a = vt_sub(a, vt_scale(n, vt_dot(a, n)));
        b = vt_sub(b, vt_scale(n, vt_dot(b, n)));
        if (vt_norm(a) < 1e-9 || vt_norm(b) < 1e-9) return q;
        theta = atan2(vt_dot(vt_cross(a, b), n), vt_dot(a, b));
    }
    theta = vt_py_min(vt_py_max(g.f + theta, 0.0), c->max_flex) - g.f;
    return vt_mul(q, vt_from_axis_angle(axis, theta));
}

static vt_quat world_turn(vt_quat q, vt_quat parent, vt_quat r) {
    return vt_normalize(vt_mul(vt_mul(vt_mul(vt_conj(parent), r), parent), q));
}

static vt_quat ball_step(vt_quat q, vt_quat parent, vt_vec p, vt_vec e, vt_vec t, double weight) {
    vt_quat r = vt_from_two_vectors(vt_sub(e, p), vt_sub(t, p));
    if (weight < 1.0) r = vt_slerp_from_identity(r, weight);
    return world_turn(q, parent, r);
}

static vt_quat collar_reach_step(vt_quat q, vt_quat parent, vt_vec pc, vt_vec ps, vt_vec t, double goal) {
    vt_vec a = vt_sub(ps, pc), b = vt_sub(t, pc);
    double lc = vt_norm(a), d = vt_norm(b);
    if (lc < 1e-9 || d < 1e-9) return q;
    double c = (lc * lc + d * d - goal * goal) / (2.0 * lc * d);
    double want = acos(vt_py_max(-1.0, vt_py_min(1.0, c)));
    vt_vec n = vt_cross(a, b);
    double nn = vt_norm(n);
    double have = atan2(nn, vt_dot(a, b));
    if (nn < 1e-12) {
        n = vt_cross(a, vt_vec3(1.0, 0.0, 0.0));
        if (vt_norm(n) < 1e-6 * lc) n = vt_cross(a, vt_vec3(0.0, 1.0, 0.0));
    }
    return world_turn(q, parent, vt_from_axis_angle(vt_unit(n), have - want));
}

static void straighten(const vt_chain *c, vt_vec bp, vt_quat br, vt_quat *local, vt_vec t) {
    vt_vec pos[VT_CCD_MAX_K + 1];
    vt_quat rot[VT_CCD_MAX_K];
    int k = c->k;
    if (k > 2) {
        vt_ccd_forward(c, bp, br, local, pos, rot);
        vt_quat r = vt_from_two_vectors(vt_sub(pos[1], pos[0]), vt_sub(t, pos[0]));
        double ang = 2.0 * acos(vt_py_min(1.0, fabs(r.w)));
        if (ang > c->collar_max_turn) r = vt_slerp_from_identity(r, c->collar_max_turn / ang);
        local[0] = world_turn(local[0], br, r);
    }
    if (c->hinge >= 0) {
        int i = c->hinge;
        vt_vec ax = vt_v(c->axis);
        local[i] = vt_mul(local[i], vt_from_axis_angle(ax, -vt_twist_angle(local[i], ax)));
    }
    int i = k > 1 ? 1 : 0;
    vt_ccd_forward(c, bp, br, local, pos, rot);
    vt_quat parent = i == 0 ? br : rot[i - 1];
    local[i] = ball_step(local[i], parent, pos[i], pos[k], t, 1.0);
}

/* Reach of the chain; *has_geom/geom/lo/hi: the hinge's geometry and range when the
 * hinge is not the first joint (as _max_reach's geoms dict). */
static double max_reach(const vt_chain *c, const vt_quat *local, int *has_geom, geom_t *geom, double *lo,
                        double *hi) {
    double reach = 0.0;
    int skip_a = -1, skip_b = -1;
    *has_geom = 0;
    if (c->hinge > 0) {
        int i = c->hinge;
        *geom = hinge_geometry(local[i], vt_v(c->axis), vt_v(c->offsets[i - 1]), vt_v(c->offsets[i]));
        reach_range(c, *geom, lo, hi);
        *has_geom = 1;
        reach += *hi;
        skip_a = i - 1;
        skip_b = i;
    }
    double rest = 0.0;             /* sum(...) starts at 0 and adds in order */
    for (int j = 0; j < c->k; j++)
        if (j != skip_a && j != skip_b) rest += vt_norm(vt_v(c->offsets[j]));
    return reach + rest;
}

int vt_ccd_run(const vt_chain *c, vt_vec bp, vt_quat br, vt_quat *local, vt_vec t, double tol, int max_iter,
               double *residual) {
    if (!(isfinite(t.x) && isfinite(t.y) && isfinite(t.z))) return VT_CCD_BAD_TARGET;
    int k = c->k;
    vt_vec pos[VT_CCD_MAX_K + 1];
    vt_quat rot[VT_CCD_MAX_K];
    for (int i = 0; i < k; i++) local[i] = vt_canonical(vt_normalize(local[i]));
    vt_ccd_forward(c, bp, br, local, pos, rot);
    int has_geom;
    geom_t geom = {0.0, 0.0, 0.0, 0.0};
    double glo = 0.0, ghi = 0.0;
    double reach = max_reach(c, local, &has_geom, &geom, &glo, &ghi);
    if (vt_dist(t, pos[0]) > reach - 1e-6 && c->hinge >= 0) {
        vt_quat hinged[VT_CCD_MAX_K];
        memcpy(hinged, local, sizeof(vt_quat) * (size_t)k);
        vt_vec ax = vt_v(c->axis);
        hinged[c->hinge] = vt_from_axis_angle(ax, vt_twist_angle(local[c->hinge], ax));
        int has_h;
        geom_t geom_h = {0.0, 0.0, 0.0, 0.0};
        double lo_h = 0.0, hi_h = 0.0;
        double reach_h = max_reach(c, hinged, &has_h, &geom_h, &lo_h, &hi_h);
        if (vt_dist(t, pos[0]) <= reach_h - 1e-6) {
            memcpy(local, hinged, sizeof(vt_quat) * (size_t)k);
            reach = reach_h;
            has_geom = has_h;
            geom = geom_h;
            glo = lo_h;
            ghi = hi_h;
            vt_ccd_forward(c, bp, br, local, pos, rot);
        }
    }
    if (vt_dist(t, pos[0]) > reach - 1e-6) {
        straighten(c, bp, br, local, t);
        vt_ccd_forward(c, bp, br, local, pos, rot);
        *residual = vt_dist(pos[k], t);
        return 0;
    }
    int it = 0;
    double res = vt_dist(pos[k], t);
    while (res > tol && it < max_iter) {
        it++;
        for (int i = k - 1; i >= 0; i--) {
            if (i < k - 1 && vt_dist(pos[k], t) < c->exact) break;
            if (i == c->hinge) {
                vt_vec ax = vt_v(c->axis);
                int cached = has_geom;
                has_geom = 0;                                   /* geoms.pop: the first sweep only */
                geom_t g = cached ? geom : hinge_geometry(local[i], ax, vt_v(c->offsets[i - 1]), vt_v(c->offsets[i]));
                if (i > 1) {
                    double lo, hi;
                    if (cached) { lo = glo; hi = ghi; }
                    else reach_range(c, g, &lo, &hi);
                    double d = vt_dist(t, pos[i - 1]);
                    if (d > hi || d < lo) {
                        double goal = d > hi ? hi - c->reach_margin : lo + c->reach_margin;
                        vt_quat gp = i == 2 ? br : rot[i - 3];
                        local[i - 2] = collar_reach_step(local[i - 2], gp, pos[i - 2], pos[i - 1], t, goal);
                        update(c, br, local, pos, rot, i - 2);
                    }
                }
                double dist = i > 0 ? vt_dist(t, pos[i - 1]) : 0.0;
                local[i] = hinge_step(c, local[i], ax, g, dist, rot[i], pos[i], pos[k], t);
            } else {
                vt_quat parent = i == 0 ? br : rot[i - 1];
                double w = (i == 0 && k > 2) ? c->collar_weight : 1.0;
                local[i] = ball_step(local[i], parent, pos[i], pos[k], t, w);
            }
            update(c, br, local, pos, rot, i);
        }
        res = vt_dist(pos[k], t);
    }
    *residual = res;
    return it | VT_CCD_REACHABLE | (res <= tol ? VT_CCD_CONVERGED : 0);
}

/* ccd.solve on flat buffers: base_pos[3], base_rot[4], local0[k*4] → local_out[k*4];
 * returns vt_ccd_run's bits (-1: target not finite). */
int vt_ccd_solve(const vt_chain *c, const double *base_pos, const double *base_rot, const double *local0,
                 const double *target, double tol, int max_iter, double *local_out, double *residual) {
    vt_quat local[VT_CCD_MAX_K];
    for (int i = 0; i < c->k; i++) local[i] = vt_q(local0 + 4 * i);
    int r = vt_ccd_run(c, vt_v(base_pos), vt_q(base_rot), local, vt_v(target), tol, max_iter, residual);
    if (r >= 0)
        for (int i = 0; i < c->k; i++) vt_q_store(local_out + 4 * i, local[i]);
    return r;
}
