/* Feet on the floor: fusion/grounding.py in C.
 *
 *   leg_of                                        fusion/grounding.py _leg
 *   two_bone                                      _two_bone (without a pole)
 *   bent_locals                                   _bent_locals
 *   ground_target / ground_sole                   Grounding._target, Grounding._sole
 *   vt_fusion_ground_quats / vt_fusion_ground     Grounding.__call__
 */
#include "fusion.h"

typedef struct { vt_quat g_hip; vt_vec p_hip; vt_quat g_knee; vt_vec p_knee; vt_quat g_ankle; vt_vec p_ankle; } leg_fk;

/* _leg */
static leg_fk leg_of(const vt_quat *q, vt_vec root, const double off[NJ][3], int hip, int knee, int ankle) {
    leg_fk l;
    vt_quat pelvis = q[0];
    l.g_hip = vt_mul(pelvis, q[hip]);
    l.p_hip = vt_add(root, vt_rotate(pelvis, off_of(off, hip)));
    l.g_knee = vt_mul(l.g_hip, q[knee]);
    l.p_knee = vt_add(l.p_hip, vt_rotate(l.g_hip, off_of(off, knee)));
    l.g_ankle = vt_mul(l.g_knee, q[ankle]);
    l.p_ankle = vt_add(l.p_knee, vt_rotate(l.g_knee, off_of(off, ankle)));
    return l;
}

/* _two_bone without a pole: the new knee and ankle */
static void two_bone(vt_vec hip, vt_vec knee, vt_vec ankle, vt_vec target, vt_vec forward, vt_vec *knee_new,
                     vt_vec *ankle_new) {
    double a = vt_dist(knee, hip), b = vt_dist(ankle, knee);
    vt_vec d_vec = vt_sub(target, hip);
    double d = vt_norm(d_vec);
    vt_vec u = d > 1e-9 ? vt_scale(d_vec, 1.0 / d) : vt_vec3(0.0, -1.0, 0.0);
    double lo = fabs(a - b) + 1e-6, hi = a + b - 1e-6;
    d = lo > d ? lo : d;                 /* min(max(d, lo), hi) as Python's max / min pick */
    d = hi < d ? hi : d;
    vt_vec thigh = vt_sub(knee, hip);
    vt_vec side = vt_sub(thigh, vt_scale(u, vt_dot(thigh, u)));
    if (vt_norm(side) < 1e-4) side = vt_sub(forward, vt_scale(u, vt_dot(forward, u)));
    double sn = vt_norm(side);
    vt_vec v = vt_scale(side, 1.0 / (1e-12 > sn ? 1e-12 : sn));
    double cos_a = (a * a + d * d - b * b) / (2 * a * d);
    cos_a = -1.0 > cos_a ? -1.0 : cos_a;
    cos_a = 1.0 < cos_a ? 1.0 : cos_a;
    double sin_a = sqrt(1.0 - cos_a * cos_a);
    *knee_new = vt_add(hip, vt_scale(vt_add(vt_scale(u, cos_a), vt_scale(v, sin_a)), a));
    *ankle_new = vt_add(hip, vt_scale(u, d));
}

/* _bent_locals: hip, knee and ankle local rotations once the knee and ankle moved */
static void bent_locals(vt_quat pelvis, const leg_fk *leg, vt_vec knee_new, vt_vec ankle_new, vt_quat g_ankle,
                        vt_quat out[3]) {
    vt_quat d_hip = vt_from_two_vectors(vt_sub(leg->p_knee, leg->p_hip), vt_sub(knee_new, leg->p_hip));
    vt_quat g_hip2 = vt_mul(d_hip, leg->g_hip);
    vt_vec shin_old = vt_rotate(d_hip, vt_sub(leg->p_ankle, leg->p_knee));
    vt_quat d_knee = vt_from_two_vectors(shin_old, vt_sub(ankle_new, knee_new));
    vt_quat g_knee2 = vt_mul(vt_mul(d_knee, d_hip), leg->g_knee);
    out[0] = vt_mul(vt_conj(pelvis), g_hip2);
    out[1] = vt_mul(vt_conj(g_hip2), g_knee2);
    out[2] = vt_mul(vt_conj(g_knee2), g_ankle);
}

/* Grounding._target: where the ankle must be (returns 1 and ``target``), or 0 when it is free */
static int ground_target(const vt_ground_params *G, vt_foot *f, vt_vec ankle, double t, vt_vec *target) {
    double speed = 0.0;
    if (f->has_last != 0.0 && t > f->last_t)
        speed = hypot(ankle.x - f->last_xz[0], ankle.z - f->last_xz[1]) / (t - f->last_t);
    f->has_last = 1.0;
    f->last_xz[0] = ankle.x;
    f->last_xz[1] = ankle.z;
    f->last_t = t;
    double height = ankle.y - G->ankle_h;
    if (f->planted != 0.0) {
        double drift = hypot(ankle.x - f->lock[0], ankle.z - f->lock[2]);
        if (height > G->exit_height) {
            f->planted = 0.0;
            f->has_heading = 0.0;
        } else if (drift > G->exit_drift) {
            f->lock[0] = ankle.x; f->lock[1] = G->ankle_h; f->lock[2] = ankle.z;
            f->has_heading = 0.0;
        }
    } else if (height < G->enter_height && speed < G->enter_speed) {
        f->planted = 1.0;
        f->has_heading = 0.0;
        f->lock[0] = ankle.x; f->lock[1] = G->ankle_h; f->lock[2] = ankle.z;
    }
    if (f->planted != 0.0) { *target = vt_v(f->lock); return 1; }
    if (ankle.y < G->ankle_h) { *target = vt_vec3(ankle.x, G->ankle_h, ankle.z); return 1; }
    return 0;
}

/* Grounding._sole */
static vt_quat ground_sole(const vt_ground_params *G, vt_foot *f, vt_quat free_q) {
    vt_quat h = vt_q(f->heading);
    double cos_half = f->has_heading != 0.0
        ? fabs(h.x * free_q.x + h.y * free_q.y + h.z * free_q.z + h.w * free_q.w) : 0.0;
    if (f->has_heading == 0.0 || 2.0 * acos(1.0 < cos_half ? 1.0 : cos_half) > G->pivot_rad) {
        vt_q_store(f->heading, free_q);
        f->has_heading = 1.0;
        h = free_q;
    }
    return h;
}

/* Grounding.__call__ on ``quats`` (24 local rotations, replaced by the grounded, canonical ones);
 * ``feet`` the GroundingState (left, right); returns the planted bits (1 left, 2 right). */
int vt_fusion_ground_quats(const vt_ground_params *G, vt_vec root, vt_quat *quats, double t, vt_foot feet[2]) {
    static const int SIDE[2][3] = {{L_HIP, L_KNEE, L_ANKLE}, {R_HIP, R_KNEE, R_ANKLE}};
    vt_quat q[NJ];
    for (int j = 0; j < NJ; j++) quats[j] = q[j] = row_normalize(quats[j]);
    vt_quat pelvis = q[0];
    vt_vec forward = vt_rotate(pelvis, vt_vec3(0.0, 0.0, 1.0));
    int planted = 0;
    for (int s = 0; s < 2; s++) {
        int hip = SIDE[s][0], knee = SIDE[s][1], ankle = SIDE[s][2];
        leg_fk leg = leg_of(q, root, G->off, hip, knee, ankle);
        vt_vec target;
        int has_target = ground_target(G, &feet[s], leg.p_ankle, t, &target);
        int is_planted = feet[s].planted != 0.0;
        if (is_planted) planted |= 1 << s;
        if (!has_target) continue;
        vt_vec k_new, a_new;
        two_bone(leg.p_hip, leg.p_knee, leg.p_ankle, target, forward, &k_new, &a_new);
        vt_quat g_ankle = is_planted ? ground_sole(G, &feet[s], vt_twist_y(leg.g_ankle)) : leg.g_ankle;
        vt_quat loc[3];
        bent_locals(pelvis, &leg, k_new, a_new, g_ankle, loc);
        quats[hip] = loc[0];
        quats[knee] = loc[1];
        quats[ankle] = loc[2];
    }
    for (int j = 0; j < NJ; j++) quats[j] = vt_canonical(quats[j]);
    return planted;
}

/* Grounding.__call__ on a (24, 4) float64 array in place; returns the planted bits. */
int vt_fusion_ground(const vt_ground_params *G, const double *root, double *local, double t, vt_foot *feet) {
    vt_quat q[NJ];
    for (int j = 0; j < NJ; j++) q[j] = vt_q(local + 4 * j);
    int planted = vt_fusion_ground_quats(G, vt_v(root), q, t, feet);
    for (int j = 0; j < NJ; j++) vt_q_store(local + 4 * j, q[j]);
    return planted;
}
