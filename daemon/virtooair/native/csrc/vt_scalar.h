/* Quaternion / 3-vector maths on doubles: ``core/scalar.py`` line for line.
 *
 * Same conventions ((x, y, z, w), Hamilton, mul(a, b) applies b first) and the same
 * operation order as the Python reference, so that with -ffp-contract=off (no fused
 * multiply-add) both give the same doubles: the equivalence tests can then hold the
 * compiled path to 1e-12 and any difference means a real divergence.
 */
#ifndef VT_SCALAR_H
#define VT_SCALAR_H

#include <math.h>

typedef struct { double x, y, z; } vt_vec;
typedef struct { double x, y, z, w; } vt_quat;

#define VT_EPS 1e-12
#define VT_PI 3.14159265358979323846

static const vt_quat VT_IDENTITY = {0.0, 0.0, 0.0, 1.0};

static inline vt_vec vt_v(const double *p) { vt_vec r = {p[0], p[1], p[2]}; return r; }
static inline vt_quat vt_q(const double *p) { vt_quat r = {p[0], p[1], p[2], p[3]}; return r; }
static inline void vt_v_store(double *p, vt_vec a) { p[0] = a.x; p[1] = a.y; p[2] = a.z; }
static inline void vt_q_store(double *p, vt_quat a) { p[0] = a.x; p[1] = a.y; p[2] = a.z; p[3] = a.w; }
static inline vt_vec vt_vec3(double x, double y, double z) { vt_vec r = {x, y, z}; return r; }
static inline vt_quat vt_quat4(double x, double y, double z, double w) { vt_quat r = {x, y, z, w}; return r; }

static inline vt_vec vt_add(vt_vec a, vt_vec b) { return vt_vec3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline vt_vec vt_sub(vt_vec a, vt_vec b) { return vt_vec3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline vt_vec vt_scale(vt_vec a, double s) { return vt_vec3(a.x * s, a.y * s, a.z * s); }
static inline double vt_dot(vt_vec a, vt_vec b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline vt_vec vt_cross(vt_vec a, vt_vec b) {
    return vt_vec3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline double vt_norm(vt_vec a) { return sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }
/* Python's ``x ** 2`` is libm's pow(x, 2.0), which differs from x * x in the last bit for
 * about 0.1 % of doubles; the compiler folds a direct pow(x, 2.0) into x * x, the
 * volatile pointer keeps the libm call (``scalar.dist`` squares with ``**``). */
static double (*volatile const vt_libm_pow)(double, double) = pow;
static inline double vt_dist(vt_vec a, vt_vec b) {
    return sqrt(vt_libm_pow(a.x - b.x, 2.0) + vt_libm_pow(a.y - b.y, 2.0) + vt_libm_pow(a.z - b.z, 2.0));
}
static inline vt_vec vt_unit(vt_vec a) {
    double n = vt_norm(a);
    if (n < VT_EPS) n = VT_EPS;        /* max(norm, eps); a NaN norm stays NaN as in Python */
    return vt_vec3(a.x / n, a.y / n, a.z / n);
}

static inline vt_quat vt_mul(vt_quat a, vt_quat b) {
    return vt_quat4(a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
                    a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
                    a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
                    a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z);
}
static inline vt_quat vt_conj(vt_quat q) { return vt_quat4(-q.x, -q.y, -q.z, q.w); }
static inline vt_quat vt_normalize(vt_quat q) {
    double n = sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    if (n < VT_EPS) return VT_IDENTITY;   /* zero -> identity; NaN falls through and stays NaN */
    return vt_quat4(q.x / n, q.y / n, q.z / n, q.w / n);
}
static inline vt_quat vt_canonical(vt_quat q) { return q.w < 0.0 ? vt_quat4(-q.x, -q.y, -q.z, -q.w) : q; }
static inline vt_vec vt_rotate(vt_quat q, vt_vec v) {
    double tx = 2.0 * (q.y * v.z - q.z * v.y), ty = 2.0 * (q.z * v.x - q.x * v.z), tz = 2.0 * (q.x * v.y - q.y * v.x);
    return vt_vec3(v.x + q.w * tx + (q.y * tz - q.z * ty), v.y + q.w * ty + (q.z * tx - q.x * tz),
                   v.z + q.w * tz + (q.x * ty - q.y * tx));
}
static inline vt_quat vt_from_axis_angle(vt_vec axis, double angle) {
    double s = sin(0.5 * angle);
    return vt_quat4(axis.x * s, axis.y * s, axis.z * s, cos(0.5 * angle));
}
static inline vt_quat vt_from_two_vectors(vt_vec a, vt_vec b) {
    a = vt_unit(a);
    b = vt_unit(b);
    double d = vt_dot(a, b);
    if (1.0 + d < 1e-9) {
        vt_vec perp = vt_cross(a, vt_vec3(1.0, 0.0, 0.0));
        if (vt_norm(perp) < 1e-6) perp = vt_cross(a, vt_vec3(0.0, 1.0, 0.0));
        return vt_normalize(vt_quat4(perp.x, perp.y, perp.z, 0.0));
    }
    vt_vec c = vt_cross(a, b);
    return vt_normalize(vt_quat4(c.x, c.y, c.z, 1.0 + d));
}
static inline vt_quat vt_slerp_from_identity(vt_quat q, double t) {
    q = vt_normalize(q);
    if (q.w < 0.0) q = vt_quat4(-q.x, -q.y, -q.z, -q.w);
    double theta = acos(q.w < 1.0 ? q.w : 1.0);     /* min(1.0, w): a NaN w gives 1.0, as Python min does */
    double s = sin(theta), wa, wb;
    if (s < 1e-6) { wa = 1.0 - t; wb = t; }
    else { wa = sin((1.0 - t) * theta) / s; wb = sin(t * theta) / s; }
    return vt_normalize(vt_quat4(wb * q.x, wb * q.y, wb * q.z, wa + wb * q.w));
}
static inline double vt_twist_angle(vt_quat q, vt_vec axis) {
    double p = q.x * axis.x + q.y * axis.y + q.z * axis.z, w = q.w;
    if (p * p + w * w < VT_EPS * VT_EPS) return 0.0;
    return 2.0 * atan2(p, w);
}
static inline vt_quat vt_twist_y(vt_quat q) { return vt_normalize(vt_quat4(0.0, q.y, 0.0, q.w)); }
static inline vt_quat vt_slerp_q(vt_quat a, vt_quat b, double t) {
    return vt_normalize(vt_mul(a, vt_slerp_from_identity(vt_mul(vt_conj(a), b), t)));
}
static inline double vt_clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

#endif
