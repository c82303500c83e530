/* Feet on the floor: fusion/grounding.py in C.
 *
 *   leg_of                                        fusion/grounding.py _leg
 *   two_bone                                      _two_bone (without a pole)
 *   bent_locals                                   _bent_locals
 *   ground_estimate                               Grounding._estimate (contact_probability)
 *   ground_pin / ground_turn                      Grounding._pin, Grounding._turn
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

/* _ramp: 1 at or below lo, 0 at or above hi, linear between */
static double ramp(double x, double lo, double hi) { return x <= lo ? 1.0 : (x >= hi ? 0.0 : (hi - x) / (hi - lo)); }

/* _unit: a contact probability from elsewhere, clamped; NaN / inf count as 0 */
static double unit_p(double x) { return isfinite(x) ? (x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x)) : 0.0; }

static vt_vec lerp3(vt_vec a, vt_vec b, double w) {
    return vt_vec3(a.x + w * (b.x - a.x), a.y + w * (b.y - a.y), a.z + w * (b.z - a.z));
}

/* Grounding._estimate: the (left, right) contact probabilities from the incoming ankles */
static void ground_estimate(const vt_ground_params *G, vt_foot feet[2], const vt_vec ankle[2], double t,
                            double out[2]) {
    for (int s = 0; s < 2; s++) {
        vt_foot *f = &feet[s];
        if (f->has_smooth == 0.0) {
            f->has_smooth = 1.0;
            f->smooth_xz[0] = ankle[s].x;
            f->smooth_xz[1] = ankle[s].z;
            f->speed = 0.0;
        } else if (f->has_last != 0.0 && t > f->last_t) {
            double dt = t - f->last_t;
            double a = 1.0 - exp(-dt / G->speed_tau_s);
            double px = f->smooth_xz[0], pz = f->smooth_xz[1];
            f->smooth_xz[0] = px + a * (ankle[s].x - px);
            f->smooth_xz[1] = pz + a * (ankle[s].z - pz);
            f->speed = hypot(f->smooth_xz[0] - px, f->smooth_xz[1] - pz) / dt;
        }
    }
    for (int s = 0; s < 2; s++) {
        int planted = feet[s].planted != 0.0;   /* a planted foot's speed goes on the exit ramp */
        out[s] = ramp(ankle[s].y - G->ankle_h, G->height_lo, G->height_hi) *
                 ramp(feet[s].speed, planted ? G->exit_speed_lo : G->speed_lo, planted ? G->exit_speed_hi : G->speed_hi);
    }
}

/* Grounding._turn: the pinned sole turned about y to stay within pivot of the leg's heading */
static vt_quat ground_turn(const vt_ground_params *G, vt_quat sole, vt_quat heading) {
    vt_quat rel = vt_twist_y(vt_mul(heading, vt_conj(vt_twist_y(sole))));
    double ang = 2.0 * atan2(rel.y, rel.w);
    ang = atan2(sin(ang), cos(ang));
    double lim = G->pivot_rad;
    if (fabs(ang) <= lim) return sole;
    double turn = ang - copysign(lim, ang);
    return vt_normalize(vt_mul(vt_quat4(0.0, sin(turn / 2), 0.0, cos(turn / 2)), sole));
}

/* grounding._ease: the shown share of the pinned point at pin phase w; touch-down 1 - (1 - w)^3,
 * lift-off smoothstep (touch-down: the height and sole; the foot stands on the pin horizontally at once) */
static double ground_ease(double w, int planted) {
    if (planted) { double r = 1.0 - w; return 1.0 - r * r * r; }
    return w * w * (3.0 - 2.0 * w);
}

/* Grounding._pin: contact state and pin weight; the ankle target and global rotation */
static void ground_pin(const vt_ground_params *G, vt_foot *f, double p, vt_vec free_p, vt_quat free_rot, double t,
                       double leash, vt_vec *target, vt_quat *rot) {
    double dt = (f->has_last == 0.0 || !(t > f->last_t)) ? 0.0 : t - f->last_t;
    f->has_last = 1.0;
    f->last_t = t;
    f->p = p;
    double step = G->blend_s > 0 ? dt / G->blend_s : 1.0;
    if (f->planted != 0.0) {
        int low = p < G->exit_p;
        if (low || hypot(free_p.x - f->lock[0], free_p.z - f->lock[2]) > leash) {
            f->planted = 0.0;
            if (f->w < 1.0 && f->has_sole != 0.0) {   /* lifted mid touch-down: go on from what was shown */
                double shown = ground_ease(f->w, 1);
                f->lock[1] = free_p.y + shown * (f->lock[1] - free_p.y);
                vt_q_store(f->sole, vt_slerp_q(free_rot, vt_q(f->sole), shown));
            }
            f->w = 1.0;
            f->stepping = low ? 0.0 : 1.0;
        }
    } else if (p >= G->enter_p && !(f->stepping != 0.0 && f->w > G->replant_w)) {
        f->planted = 1.0;
        f->stepping = 0.0;
        if (f->w > 0.0 && f->has_sole != 0.0) {
            double shown = ground_ease(f->w, 0);
            vt_v_store(f->lock, lerp3(free_p, vt_v(f->lock), shown));
            vt_q_store(f->sole, vt_slerp_q(free_rot, vt_q(f->sole), shown));
            f->w = 1.0;
        } else {
            double y = free_p.y - G->ankle_h < G->snap_height ? G->ankle_h : free_p.y;
            f->lock[0] = free_p.x; f->lock[1] = y; f->lock[2] = free_p.z;
            vt_q_store(f->sole, vt_twist_y(free_rot));
            f->has_sole = 1.0;
            f->w = 0.0;
        }
    }
    if (f->planted != 0.0) f->w = 1.0 < f->w + step ? 1.0 : f->w + step;
    else f->w = 0.0 > f->w - step ? 0.0 : f->w - step;
    if (f->w <= 0.0 || f->has_sole == 0.0) { *target = free_p; *rot = free_rot; return; }
    if (f->planted != 0.0) vt_q_store(f->sole, ground_turn(G, vt_q(f->sole), vt_twist_y(free_rot)));
    double w = ground_ease(f->w, f->planted != 0.0);
    *rot = w >= 1.0 ? vt_q(f->sole) : vt_slerp_q(free_rot, vt_q(f->sole), w);
    if (f->planted != 0.0) {   /* touch-down: on the pin horizontally at once, the height blends in */
        *target = vt_vec3(f->lock[0], free_p.y + w * (f->lock[1] - free_p.y), f->lock[2]);
        return;
    }
    *target = lerp3(free_p, vt_v(f->lock), w);
}

/* Grounding.__call__ on ``quats`` (24 local rotations, replaced by the grounded, canonical ones);
 * ``feet`` the GroundingState (left, right); ``contact`` (left, right) probabilities from elsewhere,
 * NULL: estimated from the pose; ``camera``: a fresh camera drives the legs (leash_camera).  Returns the
 * planted bits (1 left, 2 right). */
int vt_fusion_ground_quats(const vt_ground_params *G, vt_vec root, vt_quat *quats, double t, vt_foot feet[2],
                           const double *contact, int camera) {
    static const int SIDE[2][4] = {{L_HIP, L_KNEE, L_ANKLE, L_FOOT}, {R_HIP, R_KNEE, R_ANKLE, R_FOOT}};
    vt_quat q[NJ];
    for (int j = 0; j < NJ; j++) quats[j] = q[j] = row_normalize(quats[j]);
    vt_quat pelvis = q[0];
    vt_vec forward = vt_rotate(pelvis, vt_vec3(0.0, 0.0, 1.0));
    leg_fk legs[2];
    vt_vec ankles[2];
    for (int s = 0; s < 2; s++) {
        legs[s] = leg_of(q, root, G->off, SIDE[s][0], SIDE[s][1], SIDE[s][2]);
        ankles[s] = legs[s].p_ankle;
    }
    double probs[2];
    if (contact) {   /* Grounding._given: a foot the shown leg holds in the air is not planted */
        for (int s = 0; s < 2; s++)
            probs[s] = unit_p(contact[s]) * ramp(ankles[s].y - G->ankle_h, G->height_lo, G->height_hi);
    } else {
        ground_estimate(G, feet, ankles, t, probs);
    }
    int planted = 0;
    for (int s = 0; s < 2; s++) {
        int hip = SIDE[s][0], knee = SIDE[s][1], ankle = SIDE[s][2], toe = SIDE[s][3];
        const leg_fk *leg = &legs[s];
        vt_vec target;
        vt_quat g_ankle;
        double leash = camera ? G->leash_camera : G->leash;
        /* an estimate that itself looks planted drifted from the pin, it did not step (Grounding.__call__) */
        if (!contact && leg->p_ankle.y - G->ankle_h < G->height_lo && feet[s].speed < G->speed_lo)
            leash *= G->drift_leash;
        ground_pin(G, &feet[s], probs[s], leg->p_ankle, leg->g_ankle, t, leash, &target, &g_ankle);
        if (feet[s].planted != 0.0) planted |= 1 << s;
        double toe_y = target.y + vt_rotate(g_ankle, off_of(G->off, toe)).y;
        double lift = G->ankle_h - target.y;
        if (G->toe_h - toe_y > lift) lift = G->toe_h - toe_y;
        if (lift < 0.0) lift = 0.0;
        if (lift > 0.0) target.y += lift;
        if (feet[s].w <= 0.0 && lift <= 0.0) continue;
        vt_vec k_new, a_new;
        two_bone(leg->p_hip, leg->p_knee, leg->p_ankle, target, forward, &k_new, &a_new);
        vt_quat loc[3];
        bent_locals(pelvis, leg, k_new, a_new, g_ankle, loc);
        quats[hip] = loc[0];
        quats[knee] = loc[1];
        quats[ankle] = loc[2];
    }
    for (int j = 0; j < NJ; j++) quats[j] = vt_canonical(quats[j]);
    return planted;
}

/* Grounding.__call__ on a (24, 4) float64 array in place; ``contact`` as above; returns the planted bits. */
int vt_fusion_ground(const vt_ground_params *G, const double *root, double *local, double t, vt_foot *feet,
                     const double *contact, int32_t camera) {
    vt_quat q[NJ];
    for (int j = 0; j < NJ; j++) q[j] = vt_q(local + 4 * j);
    int planted = vt_fusion_ground_quats(G, vt_v(root), q, t, feet, contact, camera);
    for (int j = 0; j < NJ; j++) vt_q_store(local + 4 * j, q[j]);
    return planted;
}
