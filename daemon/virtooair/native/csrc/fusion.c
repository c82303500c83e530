/* The fusion stage's per-sample arithmetic: the Python reference line for line.
 *
 * Each function names the Python it mirrors; the operation order is the same so that,
 * built with -ffp-contract=off, both give the same doubles (tests/native/test_fusion_native.py).
 * Constants (bone offsets, rig offsets, configuration) come from Python in the ``vt_fusion_params``
 * a caller fills once (native/fusion.py), so they stay defined in one place.
 *
 *   spine_chain / spine3_world / split_spine    fusion/pelvis.py
 *   vt_fusion_compose_upper                       fusion/compose.py compose_upper (learned upper body)
 *   devices / heading / six_d / window_push       lower_body/live.py devices, heading, six_d, Window.push
 *   camera_features                               lower_body/live.py Camera.features, absent
 *   vt_fusion_inputs                              fusion/learned_legs.py LearnedLegs.inputs (+ the torso
 *                                                 of fusion/lower_body.py LowerBodyFuser.__call__)
 *   decode / attach / toward / scaled_tilt        fusion/learned_legs.py step, attach, _toward, scaled_tilt
 *   hips_to_spine3 / vt_fusion_pelvis_toward      fusion/pelvis.py hips_to_spine3, pelvis_toward
 *   vt_fusion_predict_at / _update                fusion/predict.py RotationPredictor.at, add
 *   from_rotvec / to_rotvec                       core/quat.py from_rotvec, to_rotvec
 *   vt_fusion_ground and its helpers              fusion/grounding.py Grounding.__call__, _leg, _target,
 *                                                 _sole, _two_bone, _bent_locals
 *   vt_fusion_learned_frame                       the rest of LowerBodyFuser.__call__ with the learned
 *                                                 lower body (no driving trackers, one view), LossBlend
 */
#include <stdint.h>
#include <string.h>

#include "vt_scalar.h"

/* SMPL joints (core/smpl.py J) */
enum { PELVIS = 0, L_HIP = 1, R_HIP = 2, SPINE1 = 3, L_KNEE = 4, R_KNEE = 5, SPINE2 = 6, L_ANKLE = 7,
       R_ANKLE = 8, SPINE3 = 9, L_FOOT = 10, R_FOOT = 11, HEAD = 15, L_WRIST = 20, R_WRIST = 21, NJ = 24 };
static const int LEG[8] = {1, 2, 4, 5, 7, 8, 10, 11};          /* smpl.LOWER_BODY */
static const int PARENTS[NJ] = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};
static const int NEEDED[] = {3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21};  /* live._NEEDED[1:] */

/* lower_body/features.py */
#define WINDOW 8
#define N_LEG 8
#define CAMERA_FEATURES (2 + N_LEG + 6 * N_LEG)
#define CAMERA_OFFSET (WINDOW * 15 + 6)
#define N_INPUTS (CAMERA_OFFSET + CAMERA_FEATURES + 4 * N_LEG)
#define N_QUATS (1 + N_LEG)
#define N_OUTPUTS (4 * N_QUATS + 1)

/* The joint indices and feature layout above are the structure of SMPL and of the model's
 * input; the bindings compare them with the Python modules' (vt_fusion_layout) before any use.
 * protocol/v1.py JointSource and Flag values come in vt_fusion_params (src_*, flag_*). */

/* Everything constant for one fuser; filled by native/fusion.py from the Python modules. */
typedef struct {
    double off[NJ][3];           /* smpl.DEFAULT_OFFSETS: spine chain (fusion.pelvis), devices (live) */
    double hmd_pos[3], hmd_rot[4], ctrl_pos[2][3];   /* core.rig head -> headset, wrists -> controllers */
    double window_floor_y;       /* live.Window.floor_y */
    double max_age_s;            /* features.MAX_AGE_S */
    double base_min_conf;        /* features.BASE_MIN_CONFIDENCE */
    double pelvis_tilt, smooth_s, camera_weight;   /* LearnedLegs */
    double blend_s;              /* LossBlend.blend_s */
    double learned_conf;         /* lower_body.LEARNED_CONFIDENCE */
    int64_t step_ns;             /* live.Window.step_ns */
    int32_t with_camera;
    int32_t src_gt, src_camera, src_fallback, src_tracker, src_learned;
    int64_t flag_gt, flag_person, flag_camera_ok, flag_legs_fallback, flag_grounded;
} vt_fusion_params;

/* fusion/grounding.py Grounding's constants */
typedef struct {
    double off[NJ][3];
    double ankle_h;
    double enter_height, enter_speed, exit_height, exit_drift, pivot_rad;
} vt_ground_params;

/* One foot of GroundingState (fusion/grounding.py _Foot), as doubles. */
typedef struct {
    double planted, lock[3], has_heading, heading[4], has_last, last_xz[2], last_t;
} vt_foot;

static vt_vec off_of(const double off[NJ][3], int j) { return vt_v(off[j]); }

/* ---- fusion/pelvis.py ------------------------------------------------------------- */

/* spine_chain: the root -> spine3 vector and spine3's global rotation */
static vt_vec spine_chain(const vt_fusion_params *P, vt_quat pelvis, vt_quat s1, vt_quat s2, vt_quat s3,
                          vt_quat *rot) {
    vt_quat g1 = vt_mul(pelvis, s1);
    vt_quat g2 = vt_mul(g1, s2);
    vt_vec v = vt_add(vt_add(vt_rotate(pelvis, off_of(P->off, SPINE1)), vt_rotate(g1, off_of(P->off, SPINE2))),
                      vt_rotate(g2, off_of(P->off, SPINE3)));
    *rot = vt_mul(g2, s3);
    return v;
}

/* spine3_world */
static vt_vec spine3_world(const vt_fusion_params *P, vt_vec root, vt_quat pelvis, vt_quat s1, vt_quat s2,
                           vt_quat s3, vt_quat *rot) {
    return vt_add(root, spine_chain(P, pelvis, s1, s2, s3, rot));
}

/* split_spine */
static void split_spine(vt_quat pelvis, vt_quat spine3, vt_quat out[3]) {
    vt_quat rel = vt_mul(vt_conj(pelvis), spine3);
    vt_quat third = vt_slerp_from_identity(rel, 1.0 / 3.0);
    out[0] = third;
    out[1] = third;
    out[2] = vt_mul(vt_conj(vt_mul(third, third)), rel);
}

/* hips_to_spine3: world vector from the hip centre to spine3 for this pelvis */
static vt_vec hips_to_spine3(const vt_fusion_params *P, vt_quat pelvis, vt_quat spine3) {
    vt_quat sp[3], rot;
    split_spine(pelvis, spine3, sp);
    vt_vec chain = spine_chain(P, pelvis, sp[0], sp[1], sp[2], &rot);
    vt_vec hip_mid = vt_scale(vt_add(off_of(P->off, L_HIP), off_of(P->off, R_HIP)), 0.5);
    return vt_sub(chain, vt_rotate(pelvis, hip_mid));
}

/* pelvis_toward: the pelvis with ``heading``'s yaw whose hip -> spine3 vector points along ``up``.
 * ``io``: heading[4], spine3[4], up[3] in, the pelvis out at io[11..14]. */
int vt_fusion_pelvis_toward(const vt_fusion_params *P, double *io, int iterations) {
    vt_quat heading = vt_q(io), spine3 = vt_q(io + 4), p = heading;
    vt_vec up = vt_v(io + 8);
    for (int k = 0; k < iterations; k++) {
        vt_quat d = vt_from_two_vectors(hips_to_spine3(P, p, spine3), up);
        vt_quat q = vt_mul(vt_conj(heading), vt_mul(d, p));
        p = vt_normalize(vt_mul(heading, vt_mul(q, vt_conj(vt_twist_y(q)))));
    }
    vt_q_store(io + 11, p);
    return 0;
}

/* core.quat.normalize / canonical of one row of an array, as the array path computes them */
static vt_quat row_normalize(vt_quat q) {
    double n = sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    if (n < VT_EPS) return VT_IDENTITY;
    return vt_quat4(q.x / n, q.y / n, q.z / n, q.w / n);
}

static vt_quat qf(const float *p) { return vt_quat4(p[0], p[1], p[2], p[3]); }
static void store_f32_canonical(float *p, vt_quat q) {
    q = vt_canonical(q);
    p[0] = (float)q.x; p[1] = (float)q.y; p[2] = (float)q.z; p[3] = (float)q.w;
}

/* ---- fusion/compose.py compose_upper ---------------------------------------------------
 * The learned upper body (a POSE record) on a fallback or ground-truth lower body.  The
 * record fields are read at the offsets Python's dtype gives (``rec_off``: t_sample, flags,
 * root, quats, src, conf, valid of the POSE record; flags, has_gt, gt_quats of the sample,
 * dev_valid, dev_role).  Returns 0, or -1 when the upper record has no spine3 (the Python
 * ``compose`` path then runs).  ``trackers_out``: bit k set when device slot k holds a
 * tracker with a role (``trackers_of`` then reads them).  */
int vt_fusion_compose_upper(const vt_fusion_params *P, const char *upper, const char *sample,
                            const int64_t *rec_off, int32_t n_devices, int32_t n_roles,
                            double *root_out, float *quats_out, uint8_t *src_out, double *conf_out,
                            int64_t *flags_out, int64_t *trackers_out) {
    const float *uq = (const float *)(upper + rec_off[3]);
    const uint8_t *usrc = (const uint8_t *)(upper + rec_off[4]);
    const float *uconf = (const float *)(upper + rec_off[5]);
    const uint8_t *uvalid = (const uint8_t *)(upper + rec_off[6]);
    if (!uvalid[SPINE3]) return -1;
    vt_quat s3_rot;
    vt_vec s3_pos = spine3_world(P, vt_v((const double *)(upper + rec_off[2])), qf(uq), VT_IDENTITY, VT_IDENTITY,
                                 VT_IDENTITY, &s3_rot);
    int64_t flags = (int64_t)*(const uint32_t *)(upper + rec_off[1]);
    if (sample) flags |= (int64_t)*(const uint32_t *)(sample + rec_off[7]);
    vt_quat quats[NJ];
    for (int j = 0; j < NJ; j++) { quats[j] = VT_IDENTITY; src_out[j] = (uint8_t)P->src_fallback; conf_out[j] = 0.0; }
    vt_quat q0, q1, q2;
    if (sample && *(const uint8_t *)(sample + rec_off[8])) {
        const float *gq = (const float *)(sample + rec_off[9]);
        for (int j = 0; j < NJ; j++) { quats[j] = qf(gq + 4 * j); src_out[j] = (uint8_t)P->src_gt; conf_out[j] = 1.0; }
        flags |= P->flag_gt;
        q0 = vt_normalize(quats[PELVIS]); q1 = vt_normalize(quats[SPINE1]); q2 = vt_normalize(quats[SPINE2]);
    } else {
        q0 = vt_canonical(vt_twist_y(s3_rot));
        q1 = q2 = VT_IDENTITY;
        quats[PELVIS] = q0;
        flags |= P->flag_legs_fallback;
    }
    vt_quat g;
    vt_vec reach = spine_chain(P, q0, q1, q2, VT_IDENTITY, &g);
    vt_v_store(root_out, vt_sub(s3_pos, reach));
    quats[SPINE3] = vt_mul(vt_conj(g), s3_rot);
    for (int j = 0; j < NJ; j++) {
        if (j == SPINE3 || !uvalid[j]) continue;
        quats[j] = qf(uq + 4 * j);
        src_out[j] = usrc[j];
        conf_out[j] = (double)uconf[j];
    }
    src_out[SPINE3] = usrc[SPINE3];
    conf_out[SPINE3] = (double)uconf[SPINE3];
    for (int j = 0; j < NJ; j++) store_f32_canonical(quats_out + 4 * j, row_normalize(quats[j]));
    *flags_out = flags;
    int64_t mask = 0;
    if (sample) {
        const uint8_t *valid = (const uint8_t *)(sample + rec_off[10]);
        const uint8_t *role = (const uint8_t *)(sample + rec_off[11]);
        for (int k = 3; k < n_devices && k < 63; k++)
            if (valid[k] && role[k] > 0 && role[k] < n_roles) mask |= (int64_t)1 << k;
    }
    *trackers_out = mask;
    return 0;
}

/* ---- lower_body/live.py ---------------------------------------------------------------- */

/* six_d: the first two columns of matrix(q) */
static void six_d(vt_quat q, double *out) {
    double x = q.x, y = q.y, z = q.z, w = q.w;
    out[0] = 1 - 2 * (y * y + z * z);
    out[1] = 2 * (x * y + w * z);
    out[2] = 2 * (x * z - w * y);
    out[3] = 2 * (x * y - w * z);
    out[4] = 1 - 2 * (x * x + z * z);
    out[5] = 2 * (y * z + w * x);
}

/* heading */
static vt_quat heading(vt_quat q) {
    q = vt_normalize(q);
    vt_vec fwd = vt_rotate(q, vt_vec3(0.0, 0.0, -1.0));
    vt_vec up = vt_rotate(q, vt_vec3(0.0, 1.0, 0.0));
    vt_vec d = vt_sub(fwd, vt_scale(up, fwd.y));
    double yaw = atan2(d.x, d.z);
    return vt_quat4(0.0, sin(0.5 * yaw), 0.0, cos(0.5 * yaw));
}

/* devices: headset pose, controller positions and spine3's world rotation of a pose */
static void devices(const vt_fusion_params *P, vt_vec root, const vt_quat *local, vt_vec *hp, vt_quat *hr,
                    vt_vec *lp, vt_vec *rp, vt_quat *s3) {
    vt_vec gp[NJ];
    vt_quat gr[NJ];
    gp[0] = root;
    gr[0] = vt_normalize(local[0]);
    for (size_t i = 0; i < sizeof NEEDED / sizeof NEEDED[0]; i++) {
        int j = NEEDED[i], p = PARENTS[j];
        gp[j] = vt_add(gp[p], vt_rotate(gr[p], off_of(P->off, j)));
        gr[j] = vt_mul(gr[p], vt_normalize(local[j]));
    }
    *hp = vt_add(gp[HEAD], vt_rotate(gr[HEAD], vt_v(P->hmd_pos)));
    *hr = vt_normalize(vt_mul(gr[HEAD], vt_q(P->hmd_rot)));
    *lp = vt_add(gp[L_WRIST], vt_rotate(gr[L_WRIST], vt_v(P->ctrl_pos[0])));
    *rp = vt_add(gp[R_WRIST], vt_rotate(gr[R_WRIST], vt_v(P->ctrl_pos[1])));
    *s3 = gr[SPINE3];
}

static int64_t abs64(int64_t v) { return v < 0 ? -v : v; }

/* Window.push on the window held in ``ts`` / ``v`` (13 doubles a sample: hp, hr, lp, rp) with
 * ``*n`` samples; the caller keeps room for one more.  Writes WINDOW * 15 features, returns
 * the heading. */
static vt_quat window_push(const vt_fusion_params *P, int64_t t_ns, vt_vec hp, vt_quat hr, vt_vec lp, vt_vec rp,
                           int64_t *ts, double *v, int64_t *n, double *out) {
    if (*n > 0 && t_ns <= ts[*n - 1]) *n = 0;
    int64_t m = *n;
    ts[m] = t_ns;
    double *s = v + 13 * m;
    vt_v_store(s, hp); vt_q_store(s + 3, hr); vt_v_store(s + 7, lp); vt_v_store(s + 10, rp);
    m++;
    int64_t step = P->step_ns, horizon = (WINDOW - 1) * step + step / 2;
    int64_t drop = 0;
    while (m - drop > 2 && ts[drop + 1] <= t_ns - horizon) drop++;
    if (drop) {
        memmove(ts, ts + drop, (size_t)(m - drop) * sizeof *ts);
        memmove(v, v + 13 * drop, (size_t)(m - drop) * 13 * sizeof *v);
        m -= drop;
    }
    *n = m;
    vt_quat h = heading(hr), hc = vt_conj(h);
    vt_vec o = vt_vec3(hp.x, P->window_floor_y, hp.z);
    int64_t k = m - 1;
    for (int w = 0; w < WINDOW; w++) {
        int64_t want = t_ns - w * step;
        while (k > 0 && abs64(ts[k - 1] - want) <= abs64(ts[k] - want)) k--;
        const double *e = v + 13 * k;
        double *f = out + 15 * w;
        vt_v_store(f, vt_rotate(hc, vt_sub(vt_v(e), o)));
        six_d(vt_mul(hc, vt_q(e + 3)), f + 3);
        vt_v_store(f + 9, vt_rotate(hc, vt_sub(vt_v(e + 7), o)));
        vt_v_store(f + 12, vt_rotate(hc, vt_sub(vt_v(e + 10), o)));
    }
    return h;
}

/* The packed live.Camera (native/fusion.py pack_camera): conf[8], thighs[2][4], rest[6][4], rest6[36]. */
enum { CAM_CONF = 0, CAM_THIGHS = 8, CAM_REST = 16, CAM_REST6 = 40, CAM_SIZE = 76 };

/* Camera.features / absent */
static void camera_features(const vt_fusion_params *P, const double *cam, int64_t cam_t, int64_t t_ns, vt_quat h,
                            double *x) {
    double age = cam ? (double)(t_ns - cam_t) * 1e-9 : -1.0;
    if (!cam || !(0.0 <= age && age <= P->max_age_s)) {
        for (int i = 0; i < CAMERA_FEATURES; i++) x[i] = 0.0;
        for (int i = 0; i < N_LEG; i++) vt_q_store(x + CAMERA_FEATURES + 4 * i, VT_IDENTITY);
        return;
    }
    vt_quat hc = vt_conj(h), q[N_LEG];
    q[0] = vt_mul(hc, vt_q(cam + CAM_THIGHS));
    q[1] = vt_mul(hc, vt_q(cam + CAM_THIGHS + 4));
    for (int i = 0; i < 6; i++) q[2 + i] = vt_q(cam + CAM_REST + 4 * i);
    x[0] = 1.0;
    x[1] = age;
    for (int i = 0; i < N_LEG; i++) x[2 + i] = cam[CAM_CONF + i];
    six_d(q[0], x + 10);
    six_d(q[1], x + 16);
    for (int i = 0; i < 36; i++) x[22 + i] = cam[CAM_REST6 + i];
    for (int i = 0; i < N_LEG; i++)
        vt_q_store(x + CAMERA_FEATURES + 4 * i, cam[CAM_CONF + i] >= P->base_min_conf ? vt_canonical(q[i]) : VT_IDENTITY);
}

/* LearnedLegs.inputs, and the torso the fuser derives from the same pose:
 * ``x_out`` the model's input row (float32, N_INPUTS); ``aux`` s3_pos[3], s3_rot[4] (spine3 in
 * the world), heading[4] (canonical twist_y of s3_rot: the fuser's), h[4] (the window's heading),
 * the camera's present flag as the model sees it (float32).
 * ``quats`` the pose's (24, 4) local rotations.  Returns N_INPUTS (the caller checks it
 * against features.N_INPUTS). */
int vt_fusion_inputs(const vt_fusion_params *P, const double *root, const double *quats, int64_t t_ns,
                     int64_t *win_ts, double *win_v, int64_t *win_n, const double *cam, int64_t cam_t,
                     float *x_out, double *aux) {
    vt_quat local[NJ];
    for (int j = 0; j < NJ; j++) local[j] = vt_q(quats + 4 * j);
    vt_vec r0 = vt_v(root);
    vt_quat s3_rot;
    vt_vec s3_pos = spine3_world(P, r0, vt_normalize(local[PELVIS]), vt_normalize(local[SPINE1]),
                                 vt_normalize(local[SPINE2]), vt_normalize(local[SPINE3]), &s3_rot);
    vt_v_store(aux, s3_pos);
    vt_q_store(aux + 3, s3_rot);
    vt_q_store(aux + 7, vt_canonical(vt_twist_y(s3_rot)));
    vt_vec hp, lp, rp;
    vt_quat hr, s3;
    devices(P, r0, local, &hp, &hr, &lp, &rp, &s3);
    double x[N_INPUTS];
    vt_quat h = window_push(P, t_ns, hp, hr, lp, rp, win_ts, win_v, win_n, x);
    six_d(vt_mul(vt_conj(h), s3), x + WINDOW * 15);
    camera_features(P, cam, cam_t, t_ns, h, x + CAMERA_OFFSET);
    for (int i = 0; i < N_INPUTS; i++) x_out[i] = (float)x[i];
    vt_q_store(aux + 11, h);
    aux[15] = (double)x_out[CAMERA_OFFSET];     /* step: x[0, CAMERA_OFFSET] > 0 (a camera) */
    return N_INPUTS;
}

/* ---- fusion/learned_legs.py -------------------------------------------------------------- */

/* _toward: normalised lerp from p toward q (q on p's hemisphere) by a */
static vt_quat toward(vt_quat p, vt_quat q, double a) {
    if (p.x * q.x + p.y * q.y + p.z * q.z + p.w * q.w < 0.0) q = vt_quat4(-q.x, -q.y, -q.z, -q.w);
    return vt_normalize(vt_quat4(p.x + a * (q.x - p.x), p.y + a * (q.y - p.y), p.z + a * (q.z - p.z),
                                 p.w + a * (q.w - p.w)));
}

/* scaled_tilt */
static vt_quat scaled_tilt(vt_quat q, double k) {
    if (k == 1.0) return q;
    vt_quat tw = vt_twist_y(q);
    return vt_normalize(vt_mul(tw, vt_slerp_from_identity(vt_mul(vt_conj(tw), q), k)));
}

/* step's decode of the model output: the world pelvis and the 8 leg rotations (canonical);
 * returns 0 when an output is not finite (step returns None). */
static int decode(const vt_fusion_params *P, const float *y, int cam_present, vt_quat h, vt_quat *pelvis,
                  vt_quat legs[N_LEG]) {
    for (int i = 0; i < N_OUTPUTS; i++) if (!isfinite(y[i])) return 0;
    vt_quat q[N_QUATS];
    for (int i = 0; i < N_QUATS; i++) q[i] = vt_normalize(qf(y + 4 * i));
    vt_quat p = cam_present ? q[0] : scaled_tilt(q[0], P->pelvis_tilt);
    vt_quat pc = vt_conj(p);
    legs[0] = vt_canonical(vt_mul(pc, q[1]));
    legs[1] = vt_canonical(vt_mul(pc, q[2]));
    for (int i = 2; i < N_LEG; i++) legs[i] = vt_canonical(q[i + 1]);
    *pelvis = vt_canonical(vt_mul(h, p));
    return 1;
}

/* attach: ``camera_pelvis`` NULL = the model's pelvis; ``camera_legs`` (8, 4) NULL = none, else
 * each joint where ``camera_ok`` goes ``camera_weight`` of the way to it.  ``prev`` (9 quats,
 * NULL = none) and ``prev_t`` the state's ``prev``; ``out`` the new one (pelvis + 8 legs).
 * Returns the published pelvis; ``legs_out`` the canonical legs. */
static vt_quat attach(const vt_fusion_params *P, vt_quat model_pelvis, const vt_quat model_legs[N_LEG],
                      const vt_quat *camera_pelvis, const double *camera_legs, const uint8_t *camera_ok,
                      int smooth_pelvis, int64_t t_ns, const double *prev, int64_t prev_t, double *out,
                      vt_quat legs_out[N_LEG]) {
    vt_quat o[N_QUATS], pelvis;
    for (int i = 0; i < N_LEG; i++) o[1 + i] = model_legs[i];
    if (!camera_pelvis) {
        pelvis = model_pelvis;
    } else {
        pelvis = *camera_pelvis;
        vt_quat rel = vt_mul(vt_conj(*camera_pelvis), model_pelvis);
        for (int i = 0; i < 2; i++) o[1 + i] = vt_mul(rel, o[1 + i]);
    }
    if (camera_legs && P->camera_weight > 0)
        for (int i = 0; i < N_LEG; i++)
            if (camera_ok[i]) o[1 + i] = toward(o[1 + i], vt_normalize(vt_q(camera_legs + 4 * i)), P->camera_weight);
    o[0] = pelvis;
    if (prev && P->smooth_s > 0 && 0 < t_ns - prev_t && (double)(t_ns - prev_t) < 0.25e9) {
        double a = 1.0 - exp(-(double)(t_ns - prev_t) * 1e-9 / P->smooth_s);
        for (int i = 0; i < N_QUATS; i++) o[i] = toward(vt_q(prev + 4 * i), o[i], a);
        if (!smooth_pelvis) o[0] = pelvis;
    }
    for (int i = 0; i < N_QUATS; i++) vt_q_store(out + 4 * i, o[i]);
    for (int i = 0; i < N_LEG; i++) legs_out[i] = vt_canonical(o[1 + i]);
    return o[0];
}

/* core.quat.slerp of one row (a, b normalised first, as the array path does) */
static vt_quat row_slerp(vt_quat a, vt_quat b, double t) {
    a = row_normalize(a);
    b = row_normalize(b);
    double d = a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w;
    if (d < 0.0) b = vt_quat4(-b.x, -b.y, -b.z, -b.w);
    d = fabs(d);
    double theta = acos(vt_clamp(d, -1.0, 1.0)), sin_t = sin(theta), wa, wb;
    if (sin_t < 1e-6) { wa = 1.0 - t; wb = t; }
    else { wa = sin((1.0 - t) * theta) / sin_t; wb = sin(t * theta) / sin_t; }
    return row_normalize(vt_quat4(wa * a.x + wb * b.x, wa * a.y + wb * b.y, wa * a.z + wb * b.z,
                                  wa * a.w + wb * b.w));
}

/* ---- fusion/predict.py RotationPredictor.at ------------------------------------------------ */

/* core.quat.from_rotvec of one rotation vector */
static vt_quat from_rotvec(vt_vec rv) {
    double angle = sqrt(rv.x * rv.x + rv.y * rv.y + rv.z * rv.z), half = 0.5 * angle;
    double k = angle < 1e-6 ? 0.5 - angle * angle / 48.0 : sin(half) / angle;   /* sin(x/2)/x, Taylor near 0 */
    return vt_quat4(rv.x * k, rv.y * k, rv.z * k, cos(half));
}

/* at(): ``n`` rotations ``q`` (n, 4) extrapolated ``h`` seconds at the angular velocities ``w``
 * (n, 3): normalize(mul(from_rotvec(w * h), q)) into ``out`` (n, 4). */
int vt_fusion_predict_at(const double *q, const double *w, double h, int n, double *out) {
    for (int i = 0; i < n; i++) {
        vt_vec rv = vt_vec3(w[3 * i] * h, w[3 * i + 1] * h, w[3 * i + 2] * h);
        vt_q_store(out + 4 * i, row_normalize(vt_mul(from_rotvec(rv), vt_q(q + 4 * i))));
    }
    return 0;
}

/* core.quat.to_rotvec of one rotation (canonical(normalize(q)) first, as the array path) */
static vt_vec to_rotvec(vt_quat q) {
    q = vt_canonical(row_normalize(q));
    double s = sqrt(q.x * q.x + q.y * q.y + q.z * q.z), angle = 2.0 * atan2(s, q.w);
    double k = s < 1e-9 ? 2.0 : angle / s;
    return vt_vec3(q.x * k, q.y * k, q.z * k);
}

/* add()'s filter update (a new estimate ``q_new`` (n, 4) ``dt`` seconds after the filtered ``q`` /
 * ``w``): the corrected rotations into ``q_out``, velocities into ``w_out``. */
int vt_fusion_predict_update(const double *q_new, const double *q, const double *w, double dt, double alpha,
                             double beta, int n, double *q_out, double *w_out) {
    for (int i = 0; i < n; i++) {
        vt_quat qn = row_normalize(vt_q(q_new + 4 * i));
        vt_vec wi = vt_v(w + 3 * i);
        vt_quat pred = vt_mul(from_rotvec(vt_scale(wi, dt)), vt_q(q + 4 * i));
        vt_vec r = to_rotvec(vt_canonical(vt_mul(qn, vt_conj(pred))));
        vt_q_store(q_out + 4 * i, row_normalize(vt_mul(from_rotvec(vt_scale(r, alpha)), pred)));
        double g = beta / dt;
        vt_v_store(w_out + 3 * i, vt_vec3(wi.x + g * r.x, wi.y + g * r.y, wi.z + g * r.z));
    }
    return 0;
}

/* ---- fusion/grounding.py ----------------------------------------------------------------- */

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
    double cos_half = f->has_heading != 0.0 ? fabs(h.x * free_q.x + h.y * free_q.y + h.z * free_q.z + h.w * free_q.w) : 0.0;
    if (f->has_heading == 0.0 || 2.0 * acos(1.0 < cos_half ? 1.0 : cos_half) > G->pivot_rad) {
        vt_q_store(f->heading, free_q);
        f->has_heading = 1.0;
        h = free_q;
    }
    return h;
}

/* Grounding.__call__ on ``quats`` (24 local rotations, replaced by the grounded, canonical ones);
 * ``feet`` the GroundingState (left, right); returns the planted bits (1 left, 2 right). */
static int ground(const vt_ground_params *G, vt_vec root, vt_quat *quats, double t, vt_foot feet[2]) {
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
    int planted = ground(G, vt_v(root), q, t, feet);
    for (int j = 0; j < NJ; j++) vt_q_store(local + 4 * j, q[j]);
    return planted;
}

/* ---- fusion/lower_body.py LowerBodyFuser.__call__ with the learned lower body ---------------
 * From ``learned = self.learned.step(...)`` on, for a frame without hip or foot trackers or
 * several views, once ``vt_fusion_inputs`` made the model input and Python ran the model (``y``)
 * and the camera pelvis (``cam_pelvis``, ``from_camera``); with fresh camera legs Python also ran
 * the camera filter (``camera_legs``).
 *
 * In: ``root`` / ``quats`` the composed pose, ``aux`` from vt_fusion_inputs, ``prev`` the
 * LearnedState's (9, 4) or NULL, ``track_conf`` / ``ok`` the camera's per-joint confidence and
 * usable mask, ``camera_legs`` the filtered camera legs (read when ``legs_given``).  In/out:
 * ``src`` / ``conf`` (the pose's copies), the LossBlend's ``weights`` (8), ``blend_t`` (seconds,
 * NaN = None) and ``last_good`` (8, 4); ``feet`` the GroundingState or NULL (no grounding).  Out: ``prev_out`` (9, 4) the new LearnedState.prev (its first row the
 * published pelvis), ``root_out``, ``quats_out`` (canonical float32), ``flags_io`` (in: the
 * pose's flags, out: the frame's).
 * ``ints``: t_ns, prev_t, track_flags, gt_lower, from_camera, fresh, took (the model holds the
 * camera estimate ``camera_legs`` came from), legs_given.
 * Returns 0, or -1 when the model output is not finite (nothing changed: step gives None). */
int vt_fusion_learned_frame(const vt_fusion_params *P, const vt_ground_params *G, const int64_t *ints,
                            const float *y, const double *aux, const double *cam_pelvis, const double *root,
                            const double *quats_in, double *last_good, const double *prev,
                            const double *track_conf, const uint8_t *ok, const double *camera_legs, uint8_t *src,
                            double *conf, double *weights, double *blend_t, vt_foot *feet, double *prev_out,
                            double *root_out, float *quats_out, int64_t *flags_io) {
    int64_t t_ns = ints[0], prev_t = ints[1], track_flags = ints[2];
    int gt_lower = ints[3] != 0, from_camera = ints[4] != 0, fresh = ints[5] != 0, took = ints[6] != 0;
    int legs_given = ints[7] != 0;
    int cam_present = aux[15] > 0;
    vt_quat h = vt_q(aux + 11), s3_rot = vt_q(aux + 3);
    vt_vec s3_pos = vt_v(aux);
    vt_quat model_pelvis, model_legs[N_LEG];
    if (!decode(P, y, cam_present, h, &model_pelvis, model_legs)) return -1;

    /* LossBlend.__call__(legs, t, ok): its weights and last_good (the stance pose it would
     * show is not: the learned legs stand in for it) */
    double t = (double)t_ns * 1e-9;
    double dt = isnan(*blend_t) ? 0.0 : (t - *blend_t > 0.0 ? t - *blend_t : 0.0);
    double step = P->blend_s > 0 ? dt / P->blend_s : 1.0;
    *blend_t = t;
    double cw[N_LEG], cw_min = INFINITY, cw_max = -INFINITY;
    int cw_any = 0, cw_nan = 0;
    for (int i = 0; i < N_LEG; i++) {
        int good = legs_given && ok[i];
        if (good) vt_q_store(last_good + 4 * i, vt_q(camera_legs + 4 * i));
        double v = good ? weights[i] - step : weights[i] + step;
        v = v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v);
        weights[i] = v;
        cw[i] = v;
        if (isnan(v)) cw_nan = 1;
        if (v < cw_min) cw_min = v;
        if (v > cw_max) cw_max = v;
        if (v != 0.0) cw_any = 1;
    }
    int stage_first = !P->with_camera;
    vt_quat q[NJ];
    for (int j = 0; j < NJ; j++) q[j] = vt_q(quats_in + 4 * j);
    for (int i = 0; i < N_LEG; i++) {
        int j = LEG[i];
        double seen = fresh ? track_conf[i] : 0.0;
        if (stage_first) {
            src[j] = (uint8_t)(cw[i] < 0.5 ? P->src_camera : P->src_learned);
            conf[j] = (1.0 - cw[i]) * seen + cw[i] * P->learned_conf;
        } else {
            src[j] = (uint8_t)P->src_learned;
            double c = (1.0 - 0.0) * seen + 0.0 * 0.3;              /* w is zero */
            conf[j] = isnan(c) || c >= P->learned_conf ? c : P->learned_conf;   /* np.maximum */
        }
    }
    int64_t flags = *flags_io & (gt_lower ? ~(int64_t)0 : ~P->flag_gt);
    flags |= track_flags & (P->flag_camera_ok | P->flag_person);
    if (stage_first && !cw_nan && cw_max > 0)   /* a NaN max compares false */ flags |= P->flag_legs_fallback;
    else flags &= ~P->flag_legs_fallback;

    vt_quat cp = vt_q(cam_pelvis), pelvis, legs[N_LEG];
    if (stage_first) {
        int placed = from_camera || fresh;      /* while the camera is fresh the pelvis is today's */
        pelvis = attach(P, model_pelvis, model_legs, placed ? &cp : NULL, NULL, NULL, !placed, t_ns, prev, prev_t,
                        prev_out, legs);
        if (!cw_nan && cw_min >= 1.0) {
            for (int i = 0; i < N_LEG; i++) q[LEG[i]] = legs[i];
        } else if (!cw_any) {
            for (int i = 0; i < N_LEG; i++) q[LEG[i]] = vt_q(last_good + 4 * i);
        } else {
            for (int i = 0; i < N_LEG; i++) q[LEG[i]] = row_slerp(vt_q(last_good + 4 * i), legs[i], cw[i]);
        }
    } else {
        pelvis = attach(P, model_pelvis, model_legs, from_camera ? &cp : NULL, fresh && took ? camera_legs : NULL, ok,
                        1, t_ns, prev, prev_t, prev_out, legs);
        for (int i = 0; i < N_LEG; i++) q[LEG[i]] = legs[i];
    }
    pelvis = vt_canonical(pelvis);
    vt_quat sp[3];
    split_spine(pelvis, s3_rot, sp);
    q[PELVIS] = pelvis; q[SPINE1] = sp[0]; q[SPINE2] = sp[1]; q[SPINE3] = sp[2];
    if (src[SPINE3] != P->src_gt) {
        static const int LOW_TORSO[3] = {PELVIS, SPINE1, SPINE2};
        for (int k = 0; k < 3; k++)
            if (src[LOW_TORSO[k]] != P->src_tracker) src[LOW_TORSO[k]] = (uint8_t)P->src_learned;
    }
    if (from_camera) src[PELVIS] = (uint8_t)P->src_camera;
    vt_quat rot;
    vt_vec r0 = vt_v(root);
    vt_vec p1 = spine3_world(P, r0, q[PELVIS], q[SPINE1], q[SPINE2], q[SPINE3], &rot);
    vt_vec r = vt_vec3(r0.x + (s3_pos.x - p1.x), r0.y + (s3_pos.y - p1.y), r0.z + (s3_pos.z - p1.z));
    vt_v_store(root_out, r);
    if (feet) {
        if (ground(G, r, q, t, feet)) flags |= P->flag_grounded;
    }
    for (int j = 0; j < NJ; j++) store_f32_canonical(quats_out + 4 * j, q[j]);
    *flags_io = flags;
    return 0;
}

/* ---- the same entry points with their arguments in one struct ------------------------------
 * ctypes converts each argument on every call (a few hundred ns each): the bindings fill these
 * structs once and change only what changes per frame. */
typedef struct {
    const vt_fusion_params *P;
    const double *root, *quats;
    int64_t t_ns;
    int64_t *win_ts;
    double *win_v;
    int64_t *win_n;
    const double *cam;
    int64_t cam_t;
    float *x_out;
    double *aux;
} vt_inputs_args;

int vt_fusion_inputs_packed(const vt_inputs_args *a) {
    return vt_fusion_inputs(a->P, a->root, a->quats, a->t_ns, a->win_ts, a->win_v, a->win_n, a->cam, a->cam_t,
                            a->x_out, a->aux);
}

typedef struct {
    const vt_fusion_params *P;
    const vt_ground_params *G;
    const float *y;
    const double *aux, *cam_pelvis, *root, *quats_in;
    double *last_good;
    const double *prev, *track_conf;
    const uint8_t *ok;
    const double *camera_legs;
    uint8_t *src;
    double *conf, *weights;
    vt_foot *feet;
    double *prev_out, *root_out;
    float *quats_out;
    int64_t ints[8];             /* the scalars, set per call without an array */
    int64_t flags;
    double blend_t;
} vt_frame_args;

int vt_fusion_learned_frame_packed(vt_frame_args *a) {
    return vt_fusion_learned_frame(a->P, a->G, a->ints, a->y, a->aux, a->cam_pelvis, a->root, a->quats_in,
                                   a->last_good, a->prev, a->track_conf, a->ok, a->camera_legs, a->src, a->conf,
                                   a->weights, &a->blend_t, a->feet, a->prev_out, a->root_out, a->quats_out,
                                   &a->flags);
}

/* The struct sizes, for the bindings to check their ctypes mirrors against (a field added on
 * one side only would otherwise read garbage). */
void vt_fusion_sizes(int64_t *out) {
    out[0] = (int64_t)sizeof(vt_fusion_params);
    out[1] = (int64_t)sizeof(vt_ground_params);
    out[2] = (int64_t)sizeof(vt_foot);
    out[3] = (int64_t)sizeof(vt_inputs_args);
    out[4] = (int64_t)sizeof(vt_frame_args);
}

/* The layout constants, for the bindings to compare with core/smpl.py, lower_body/features.py
 * and lower_body/live.py: WINDOW, N_LEG, CAMERA_OFFSET, N_INPUTS, N_OUTPUTS, LEG[8], PARENTS[24],
 * NEEDED[13] (50 values). */
void vt_fusion_layout(int64_t *out) {
    int k = 0;
    out[k++] = WINDOW; out[k++] = N_LEG; out[k++] = CAMERA_OFFSET; out[k++] = N_INPUTS; out[k++] = N_OUTPUTS;
    for (int i = 0; i < N_LEG; i++) out[k++] = LEG[i];
    for (int i = 0; i < NJ; i++) out[k++] = PARENTS[i];
    for (size_t i = 0; i < sizeof NEEDED / sizeof NEEDED[0]; i++) out[k++] = NEEDED[i];
}
