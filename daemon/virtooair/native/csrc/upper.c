/* The learned upper body's per-sample arithmetic in C (upper_body/solver.py's common
 * case: headset and both controllers usable, arm span usable).  The network itself still
 * runs in onnxruntime between the two calls:
 *
 *   vt_ub_prepare   solver.check_device (headset, both controllers), the span check of
 *                   UpperBodySolver.solve, features.build_inputs ("world" / "heading"),
 *                   features.heading
 *   vt_ub_finish    assemble.device_targets, assemble.from_network, assemble.limit_spine3
 *                   (when the solver has a floor), assemble.refine (CCD of
 *                   the neck and both arms, ccd.c; the arms' swivel, swivel.turn),
 *                   assemble.finish, and the POSE record
 *                   writing of UpperBodySolver.solve (root, canonical float32 quats, src
 *                   with the CCD-moved test, conf, valid, flags)
 *
 * The skeleton (neck and arm chains, head and neck offsets) is the user's, set from Python
 * for one calibration (UpperBodySolver.skeleton_of): vt_ub_prepare hands a sample whose
 * arm span / head height differ (bit for bit) from the ones the params hold back to Python
 * (VT_UB_RESCALE), which sets the skeleton and calls again.
 *
 * Anything else (a lost or broken device, a bad span, a non-finite result) is left to
 * the Python reference, which also owns the held-pose state: these functions only write
 * the work struct, the record and the copy of the last good record.
 * Every constant (offsets, rig, limits, templates, record layouts) comes from Python in
 * vt_ub_params (native/upper.py), mirrored there by a numpy dtype.
 */
#include <stdint.h>
#include <string.h>
#include "vt_ccd.h"

#define NJ 24
#define N_TARGETS 8

typedef struct {
    vt_chain neck;                   /* assemble.Skeleton.neck of the calibration below */
    vt_chain arm[2];                 /* its arms, left, right */
    double off_head[3], off_neck[3]; /* its offsets of head and neck */
    double hmd_pos[3], hmd_rot_inv[4];           /* rig.HEAD_TO_HMD_POS, conj(HEAD_TO_HMD_ROT) */
    double ctrl_pos[2][3], ctrl_rot_inv[2][4];   /* rig.WRIST_TO_CONTROLLER_*, rotation conjugated */
    double hmd_off_inv[4];           /* features._HMD_OFF_INV */
    double up[3];                    /* features._UP */
    double lift[3];                  /* solver._LIFT */
    double cos_half_changed;         /* solver._COS_HALF_CHANGED */
    double max_abs_pos, unit_tol;    /* solver._MAX_ABS_POS, _UNIT_TOL */
    double span_lo, span_hi, default_span;   /* calibration.ARM_SPAN_RANGE, default_arm_span() */
    double max_reach;                /* features.MAX_REACH */
    double floor_y;                  /* UpperBodySolver.floor_y (when limit_spine3) */
    double pelvis_max_height, spine_length, default_head_height;  /* assemble.PELVIS_MAX_HEIGHT, SPINE_LENGTH, */
                                                                   /* DEFAULT_HEAD_HEIGHT */
    double off_spine[3][3];          /* smpl offsets of spine1..3 */
    int32_t target_index[N_TARGETS]; /* features.TARGET_INDICES */
    int32_t spine3;
    int32_t slot[3];                 /* layouts.HMD, LEFT, RIGHT */
    int32_t smp_t, smp_flags, smp_dev_valid, smp_dev_pos, smp_dev_rot, smp_arm_span;   /* TRACKER_SAMPLE offsets */
    int32_t smp_head_height, smp_t_clock;
    int32_t limit_spine3;            /* 0: UpperBodySolver.floor_y is None */
    int32_t skel_set;                /* 0: no skeleton set yet */
    uint32_t skel_span, skel_head_height;   /* the sample fields' float32 bits the skeleton is for */
    int32_t pose_t, pose_flags, pose_root, pose_quats, pose_src, pose_conf, pose_valid, pose_size;  /* POSE */
    uint32_t flag_ground_truth, flag_out_of_reach[2];
    float conf_template[NJ];         /* solver._CONF_TEMPLATE */
    uint8_t src_template[NJ], valid_template[NJ];   /* solver._SRC/_VALID_TEMPLATE */
    uint8_t src_ccd, src_learned;    /* JointSource.CCD / LEARNED_IK */
    double chest_tau_s;              /* chest.Chest's time constant (0: off) */
    int64_t chest_gap_ns;            /* chest.GAP_S: a longer pause starts it afresh */
    double swivel_prior[2][4];       /* swivel.PRIOR (left, right) */
    double swivel_shrink;            /* the solver's arm_swivel (0: off) */
    double swivel_fade_cos;          /* swivel.FADE_COS */
    double swivel_w[2][136];         /* the learned swivel's weights (left, right): swivel.expand(FEATURES) */
    double swivel_max_turn;          /* swivel.MAX_TURN */
    int32_t hand_inputs;             /* the network takes the controllers' rotations (inputs = "hands") */
} vt_ub_params;

typedef struct {
    int64_t t;                       /* t_sample of the last sample vt_ub_prepare accepted */
    double hmd_pos[3], hmd_rot[4];   /* its checked device poses (written only on acceptance: */
                                     /* they are the solver's last good hands) */
    double ctrl_pos[2][3], ctrl_rot[2][4];
    double heading[4];
    double span;
    double max_y;                    /* assemble.pelvis_max_y of the sample (+inf: no limit) */
    double residual[3];              /* CCD of neck, left, right (diagnostics, tests) */
    int32_t ccd[3];                  /* their vt_ccd_run bits */
    uint32_t flags;                  /* the sample's flags without GROUND_TRUTH */
    float x[22];                     /* network input: the paper's 10, the hands' 12 (hand_inputs) */
    float y[32];                     /* network output, copied in by the caller */
    int64_t clock;                   /* layouts.sample_clock of that sample: what the chest filter runs on */
    double chest[4];                 /* chest.Chest's state: the smoothed spine3 relative to the heading, */
    double neck[4];                  /* the smoothed neck (local), */
    int64_t chest_t;                 /* the sample clock they are of, */
    int32_t chest_set;               /* 0: none yet (the Python path shares these fields) */
} vt_ub_work;

#define VT_UB_PYTHON 1               /* vt_ub_prepare: leave this sample to the reference */
#define VT_UB_RESCALE 2              /* vt_ub_prepare: set the skeleton for this calibration, call again */
#define VT_UB_UNREACHABLE_L 1        /* vt_ub_finish bits */
#define VT_UB_UNREACHABLE_R 2
#define VT_UB_NOT_CONVERGED_L 4
#define VT_UB_NOT_CONVERGED_R 8
#define VT_UB_NONFINITE 16
#define VT_UB_LOWERED 32

int vt_ub_params_size(void) { return (int)sizeof(vt_ub_params); }
int vt_ub_work_size(void) { return (int)sizeof(vt_ub_work); }

/* solver.check_device: 1 and the unit quaternion when the pose is usable. */
static int check_device(const vt_ub_params *P, const double *p, const double *q, double *pos, double *rot) {
    for (int i = 0; i < 3; i++)
        if (!(isfinite(p[i]) && fabs(p[i]) <= P->max_abs_pos)) return 0;
    for (int i = 0; i < 4; i++)
        if (!isfinite(q[i])) return 0;
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (fabs(n - 1.0) > P->unit_tol) return 0;
    for (int i = 0; i < 3; i++) pos[i] = p[i];
    for (int i = 0; i < 4; i++) rot[i] = q[i] / n;
    return 1;
}

/* features.heading for one quaternion. */
static vt_quat heading(const vt_ub_params *P, vt_quat hmd_rot) {
    vt_quat q = vt_normalize(hmd_rot);
    vt_vec fwd = vt_rotate(q, vt_vec3(0.0, 0.0, -1.0));
    vt_vec up = vt_rotate(q, vt_v(P->up));
    vt_vec d = vt_sub(fwd, vt_scale(up, fwd.y));
    double yaw = atan2(d.x, d.z);
    return vt_from_axis_angle(vt_v(P->up), yaw);
}

/* features.clamp_reach */
static vt_vec clamp_reach(double max_reach, vt_vec v) {
    double n = sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    if (!(n > max_reach)) return v;
    double s = max_reach / n;
    return vt_vec3(v.x * s, v.y * s, v.z * s);
}

int vt_ub_prepare(const vt_ub_params *P, const uint8_t *smp, vt_ub_work *w, int heading_frame) {
    double raw_pos[3][3], raw_rot[3][4], pos[3][3], rot[3][4];
    for (int d = 0; d < 3; d++) {
        if (!smp[P->smp_dev_valid + P->slot[d]]) return VT_UB_PYTHON;
        memcpy(raw_pos[d], smp + P->smp_dev_pos + 24 * P->slot[d], sizeof raw_pos[d]);
        memcpy(raw_rot[d], smp + P->smp_dev_rot + 32 * P->slot[d], sizeof raw_rot[d]);
    }
    float span32;
    memcpy(&span32, smp + P->smp_arm_span, sizeof span32);
    double span = (double)span32;
    if (span == 0.0) span = P->default_span;
    else if (!(isfinite(span) && P->span_lo <= span && span <= P->span_hi)) return VT_UB_PYTHON;
    uint32_t span_bits, hh_bits;
    memcpy(&span_bits, smp + P->smp_arm_span, sizeof span_bits);
    memcpy(&hh_bits, smp + P->smp_head_height, sizeof hh_bits);
    if (!P->skel_set || span_bits != P->skel_span || hh_bits != P->skel_head_height) return VT_UB_RESCALE;
    for (int d = 0; d < 3; d++)
        if (!check_device(P, raw_pos[d], raw_rot[d], pos[d], rot[d])) return VT_UB_PYTHON;
    memcpy(w->hmd_pos, pos[0], sizeof w->hmd_pos);
    memcpy(w->hmd_rot, rot[0], sizeof w->hmd_rot);
    for (int k = 0; k < 2; k++) {
        memcpy(w->ctrl_pos[k], pos[1 + k], sizeof w->ctrl_pos[k]);
        memcpy(w->ctrl_rot[k], rot[1 + k], sizeof w->ctrl_rot[k]);
    }
    int64_t t;
    uint32_t flags;
    memcpy(&t, smp + P->smp_t, sizeof t);
    memcpy(&flags, smp + P->smp_flags, sizeof flags);
    w->t = t;
    int64_t clock;
    memcpy(&clock, smp + P->smp_t_clock, sizeof clock);
    w->clock = clock != 0 ? clock : t;     /* layouts.sample_clock */
    w->flags = flags & ~P->flag_ground_truth;
    w->span = span;
    /* assemble.pelvis_max_y */
    w->max_y = INFINITY;
    if (P->limit_spine3) {
        float hh32;
        memcpy(&hh32, smp + P->smp_head_height, sizeof hh32);
        double hh = (double)hh32;
        double scale = isfinite(hh) && hh > 0.0 ? hh / P->default_head_height : 1.0;
        w->max_y = P->floor_y + P->pelvis_max_height + (vt_py_max(1.0, scale) - 1.0) *
                   (P->pelvis_max_height + P->spine_length);
    }
    /* features.build_inputs */
    vt_vec hp = vt_v(w->hmd_pos);
    vt_quat q = vt_normalize(vt_q(w->hmd_rot));
    vt_vec vl = vt_sub(vt_v(w->ctrl_pos[0]), hp), vr = vt_sub(vt_v(w->ctrl_pos[1]), hp);
    vl = vt_vec3(vl.x / span, vl.y / span, vl.z / span);
    vr = vt_vec3(vr.x / span, vr.y / span, vr.z / span);
    vl = clamp_reach(P->max_reach, vl);
    vr = clamp_reach(P->max_reach, vr);
    vt_quat h = VT_IDENTITY;
    if (heading_frame) {
        h = heading(P, q);
        vt_quat hi = vt_conj(h);
        q = vt_mul(vt_mul(hi, q), vt_q(P->hmd_off_inv));
        vl = vt_rotate(hi, vl);
        vr = vt_rotate(hi, vr);
    }
    q = vt_canonical(q);
    vt_q_store(w->heading, h);
    float *x = w->x;
    x[0] = (float)q.x; x[1] = (float)q.y; x[2] = (float)q.z; x[3] = (float)q.w;
    x[4] = (float)vl.x; x[5] = (float)vl.y; x[6] = (float)vl.z;
    x[7] = (float)vr.x; x[8] = (float)vr.y; x[9] = (float)vr.z;
    if (P->hand_inputs) {               /* each controller's rotation, the first two matrix columns */
        for (int k = 0; k < 2; k++) {
            vt_quat c = vt_normalize(vt_q(w->ctrl_rot[k]));
            if (heading_frame) c = vt_mul(vt_conj(h), c);
            c = vt_normalize(c);                                    /* core.quat.to_matrix */
            double xx = c.x * c.x, yy = c.y * c.y, zz = c.z * c.z, xy = c.x * c.y, xz = c.x * c.z, yz = c.y * c.z;
            double wx = c.w * c.x, wy = c.w * c.y, wz = c.w * c.z;
            float *o = x + 10 + 6 * k;
            o[0] = (float)(1 - 2 * (yy + zz)); o[1] = (float)(2 * (xy + wz)); o[2] = (float)(2 * (xz - wy));
            o[3] = (float)(2 * (xy - wz)); o[4] = (float)(1 - 2 * (xx + zz)); o[5] = (float)(2 * (yz + wx));
        }
    }
    return 0;
}

/* assemble._detach1 */
static void detach(vt_vec dev_pos, vt_quat dev_rot, vt_vec off_pos, vt_quat off_rot_inv, vt_vec *pos, vt_quat *rot) {
    *rot = vt_normalize(vt_mul(dev_rot, off_rot_inv));
    *pos = vt_sub(dev_pos, vt_rotate(*rot, off_pos));
}

/* assemble.finish: head and wrist local rotations from the devices. */
static void finish(const vt_ub_params *P, vt_vec bp, vt_quat br, vt_quat *local, vt_quat head_rot,
                   const vt_quat *wrist_rot) {
    vt_quat g_neck = vt_mul(br, local[P->neck.joints[0]]);
    local[P->neck.end] = vt_normalize(vt_mul(vt_conj(g_neck), head_rot));
    for (int s = 0; s < 2; s++) {
        const vt_chain *c = &P->arm[s];
        vt_quat l[VT_CCD_MAX_K], rot[VT_CCD_MAX_K];
        vt_vec pos[VT_CCD_MAX_K + 1];
        for (int i = 0; i < c->k; i++) l[i] = local[c->joints[i]];
        vt_ccd_forward(c, bp, br, l, pos, rot);
        local[c->end] = vt_normalize(vt_mul(vt_conj(rot[c->k - 1]), wrist_rot[s]));
    }
}

/* assemble.hung_pelvis_y: the pelvis hung from the head joint through the neck and the
 * fusion's torso (fusion.pelvis.split_spine / spine_chain: upright pelvis, bend in thirds). */
static double hung_pelvis_y(const vt_ub_params *P, vt_vec head_pos, vt_quat s3r, vt_quat neck_local) {
    vt_vec v = vt_add(vt_v(P->off_neck), vt_rotate(neck_local, vt_v(P->off_head)));
    double s3y = head_pos.y - vt_rotate(s3r, v).y;
    vt_quat pelvis = vt_canonical(vt_twist_y(s3r));
    vt_quat rel = vt_mul(vt_conj(pelvis), s3r);
    vt_quat third = vt_slerp_from_identity(rel, 1.0 / 3.0);
    vt_quat g1 = vt_mul(pelvis, third);
    vt_quat g2 = vt_mul(g1, third);
    vt_vec chain = vt_add(vt_add(vt_rotate(pelvis, vt_v(P->off_spine[0])), vt_rotate(g1, vt_v(P->off_spine[1]))),
                          vt_rotate(g2, vt_v(P->off_spine[2])));
    return s3y - chain.y;
}

#define LIMIT_STEPS 40               /* assemble._LIMIT_STEPS, _LIMIT_TOL, _LIMIT_GAP */
#define LIMIT_TOL 1e-6
#define LIMIT_GAP 1e-10
#define LOWEST_GRID 32               /* assemble._LOWEST_GRID */

static vt_quat lean_at(vt_vec ax, double phi, vt_quat tw) { return vt_normalize(vt_mul(vt_from_axis_angle(ax, phi), tw)); }

/* assemble.lowered_spine3: 1 and *out when a turn toward upright brings the hung pelvis to
 * max_y (or as low as it goes). */
static int lowered_spine3(const vt_ub_params *P, vt_vec head_pos, vt_quat s3r, vt_quat neck_local, double max_y,
                          vt_quat *out) {
    if (hung_pelvis_y(P, head_pos, s3r, neck_local) <= max_y) return 0;
    vt_quat tw = vt_twist_y(s3r);
    vt_quat sw = vt_mul(s3r, vt_conj(tw));
    if (sw.w < 0.0) sw = vt_quat4(-sw.x, -sw.y, -sw.z, -sw.w);
    double sn = sqrt(sw.x * sw.x + sw.z * sw.z);
    if (sn < 1e-12) return 0;
    vt_vec ax = vt_vec3(sw.x / sn, 0.0, sw.z / sn);
    double theta = 2.0 * atan2(sn, sw.w);
    double best;
    double f_lo = hung_pelvis_y(P, head_pos, lean_at(ax, 0.0, tw), neck_local) - max_y;
    if (f_lo <= 0.0) {
        double lo = 0.0, hi = theta;
        double f_hi = hung_pelvis_y(P, head_pos, lean_at(ax, theta, tw), neck_local) - max_y;
        double w_lo = f_lo, w_hi = f_hi;
        int kept = 0;
        for (int i = 0; i < LIMIT_STEPS; i++) {
            if (f_lo > -LIMIT_TOL || hi - lo < LIMIT_GAP) break;
            double x = (lo * w_hi - hi * w_lo) / (w_hi - w_lo);
            if (!(lo < x && x < hi)) x = 0.5 * (lo + hi);
            double fx = hung_pelvis_y(P, head_pos, lean_at(ax, x, tw), neck_local) - max_y;
            if (fx <= 0.0) {
                lo = x; f_lo = fx; w_lo = fx;
                if (kept == -1) w_hi *= 0.5;
                kept = -1;
            } else {
                hi = x; w_hi = fx;
                if (kept == 1) w_lo *= 0.5;
                kept = 1;
            }
        }
        best = lo;
    } else {
        double top = INFINITY;
        best = theta;
        for (int k = 0; k <= LOWEST_GRID; k++) {
            double phi = theta * (double)k / (double)LOWEST_GRID;
            double h = hung_pelvis_y(P, head_pos, lean_at(ax, phi, tw), neck_local);
            if (h < top) {
                best = phi;
                top = h;
            }
        }
        if (best >= theta) return 0;
    }
    *out = lean_at(ax, best, tw);
    return 1;
}

/* chest._nlerp: one low-pass step from prev toward q (the nearer sign), normalised. */
static vt_quat nlerp_step(vt_quat prev, vt_quat q, double a) {
    if (prev.x * q.x + prev.y * q.y + prev.z * q.z + prev.w * q.w < 0.0) q = vt_quat4(-q.x, -q.y, -q.z, -q.w);
    return vt_normalize(vt_quat4(prev.x + a * (q.x - prev.x), prev.y + a * (q.y - prev.y),
                                 prev.z + a * (q.z - prev.z), prev.w + a * (q.w - prev.w)));
}

static void store4(double *d, vt_quat q) {
    d[0] = q.x; d[1] = q.y; d[2] = q.z; d[3] = q.w;
}

/* chest.Chest.smooth: the network's spine3 (world) low-passed relative to the headset's heading,
   and its neck (local) as it is; *neck in and out. */
static vt_quat smooth_chest(const vt_ub_params *P, vt_ub_work *w, vt_quat s3r, vt_quat *neck) {
    vt_quat hh = heading(P, vt_q(w->hmd_rot));
    vt_quat rel = vt_normalize(vt_mul(vt_conj(hh), s3r));
    vt_quat n = vt_normalize(*neck);
    int64_t dt = w->clock - w->chest_t;
    if (!w->chest_set || dt < 0 || dt > P->chest_gap_ns) {
        store4(w->chest, rel);
        store4(w->neck, n);
        w->chest_t = w->clock;
        w->chest_set = 1;
        *neck = n;
        return s3r;
    }
    vt_quat prev = vt_q(w->chest);
    if (dt == 0) {
        *neck = vt_q(w->neck);
        return vt_normalize(vt_mul(hh, prev));
    }
    double a = 1.0 - exp(-(double)dt * 1e-9 / P->chest_tau_s);
    vt_quat f = nlerp_step(prev, rel, a);
    n = nlerp_step(vt_q(w->neck), n, a);
    store4(w->chest, f);
    store4(w->neck, n);
    w->chest_t = w->clock;
    *neck = n;
    return vt_normalize(vt_mul(hh, f));
}

/* assemble.spine3_from_head */
static vt_vec spine3_from_head(const vt_ub_params *P, vt_vec head_pos, vt_quat s3r, vt_quat neck_local) {
    vt_quat gn = vt_mul(s3r, neck_local);
    vt_vec neck = vt_sub(head_pos, vt_rotate(gn, vt_v(P->off_head)));
    return vt_sub(neck, vt_rotate(s3r, vt_v(P->off_neck)));
}

/* swivel.turn: the shoulder's local rotation once the arm (collar, shoulder, elbow in ``l``) is turned
 * about its shoulder -> wrist line by the share of the learned swivel, weights ``w`` . swivel.FEATURES
 * (``hh``: the headset's heading; ``m``: the wrist's mean local rotation). */
static vt_quat swivel_arm(const vt_ub_params *P, const vt_chain *c, vt_vec bp, vt_quat br, const vt_quat *l,
                          vt_quat hand_rot, vt_quat hh, const double *m, const double *w) {
    vt_vec pos[VT_CCD_MAX_K + 1];
    vt_quat rot[VT_CCD_MAX_K];
    vt_ccd_forward(c, bp, br, l, pos, rot);
    vt_vec d = vt_sub(pos[3], pos[1]);
    double n = vt_norm(d);
    if (P->swivel_shrink <= 0.0 || !(n > 1e-9)) return l[1];
    vt_vec a = vt_scale(d, 1.0 / n);
    vt_quat inv_e = vt_conj(rot[2]);
    vt_quat x0 = vt_mul(inv_e, hand_rot);
    vt_quat x1 = vt_mul(inv_e, vt_mul(vt_quat4(-a.x, -a.y, -a.z, 0.0), hand_rot));
    double A = x0.x * m[0] + x0.y * m[1] + x0.z * m[2] + x0.w * m[3];
    double B = x1.x * m[0] + x1.y * m[1] + x1.z * m[2] + x1.w * m[3];
    double fade = vt_py_min(1.0, fabs(A) / P->swivel_fade_cos);
    double sign = A >= 0.0 ? 1.0 : -1.0;
    /* swivel._features */
    vt_quat hc = vt_conj(hh);
    vt_quat h = vt_mul(hc, hand_rot);
    vt_vec c0 = vt_rotate(h, vt_vec3(1.0, 0.0, 0.0)), c1 = vt_rotate(h, vt_vec3(0.0, 1.0, 0.0));
    vt_vec ax = vt_rotate(hc, a);
    double span = vt_norm(vt_sub(pos[1], pos[2])) + vt_norm(vt_sub(pos[2], pos[3]));
    double reach = span > 1e-9 ? vt_norm(vt_sub(pos[1], pos[3])) / span : 0.0;
    vt_quat q = x0.w < 0.0 ? vt_quat4(-x0.x, -x0.y, -x0.z, -x0.w) : x0;     /* scalar.to_rotvec */
    double qs = sqrt(q.x * q.x + q.y * q.y + q.z * q.z);
    double k = qs < 1e-9 ? 2.0 : 2.0 * atan2(qs, q.w) / qs;
    double f[16] = {2.0 * fade * atan2(sign * B, sign * A), fabs(A), c0.x, c1.x, c0.y, c1.y, c0.z, c1.z,
                    ax.x, ax.y, ax.z, reach, k * q.x, k * q.y, k * q.z, 1.0};
    double psi = 0.0;
    for (int i = 0; i < 16; i++) psi += w[i] * f[i];
    int at = 16;                                 /* swivel.expand: products i <= j, the bias left out */
    for (int i = 0; i < 15; i++)
        for (int j = i; j < 15; j++) psi += w[at++] * (f[i] * f[j]);
    psi = vt_py_max(-P->swivel_max_turn, vt_py_min(P->swivel_max_turn, psi));
    double u = 0.5 * P->swivel_shrink * psi;
    vt_quat r = vt_quat4(a.x * sin(u), a.y * sin(u), a.z * sin(u), cos(u));
    return vt_normalize(vt_mul(vt_conj(rot[0]), vt_mul(r, rot[1])));
}

/* assemble.refine's CCD of one chain on the 24 local rotations. */
static int refine_chain(const vt_chain *c, vt_vec bp, vt_quat br, vt_quat *local, vt_vec target, double tol,
                        int max_iter, double *residual) {
    vt_quat l[VT_CCD_MAX_K];
    for (int i = 0; i < c->k; i++) l[i] = local[c->joints[i]];
    int r = vt_ccd_run(c, bp, br, l, target, tol, max_iter, residual);
    for (int i = 0; i < c->k; i++) local[c->joints[i]] = l[i];
    return r;
}

int vt_ub_finish(const vt_ub_params *P, vt_ub_work *w, double tol, int max_iter, uint8_t *rec, uint8_t *last) {
    /* assemble.device_targets */
    vt_vec head_pos, wrist_pos[2];
    vt_quat head_rot, wrist_rot[2];
    detach(vt_v(w->hmd_pos), vt_q(w->hmd_rot), vt_v(P->hmd_pos), vt_q(P->hmd_rot_inv), &head_pos, &head_rot);
    for (int s = 0; s < 2; s++)
        detach(vt_v(w->ctrl_pos[s]), vt_q(w->ctrl_rot[s]), vt_v(P->ctrl_pos[s]), vt_q(P->ctrl_rot_inv[s]),
               &wrist_pos[s], &wrist_rot[s]);
    /* assemble.from_network (its finish is skipped: refine's finish overwrites all it sets) */
    vt_quat local[NJ], net[NJ];
    for (int j = 0; j < NJ; j++) local[j] = VT_IDENTITY;
    for (int i = 1; i < N_TARGETS; i++)
        local[P->target_index[i]] = vt_quat4((double)w->y[4 * i], (double)w->y[4 * i + 1], (double)w->y[4 * i + 2],
                                             (double)w->y[4 * i + 3]);
    vt_quat q0 = vt_quat4((double)w->y[0], (double)w->y[1], (double)w->y[2], (double)w->y[3]);
    vt_quat s3r = vt_normalize(vt_mul(vt_q(w->heading), q0));
    if (P->chest_tau_s > 0.0) s3r = smooth_chest(P, w, s3r, &local[P->neck.joints[0]]);
    vt_vec s3p = spine3_from_head(P, head_pos, s3r, local[P->neck.joints[0]]);
    int status = 0;
    /* assemble.limit_spine3 */
    if (w->max_y < INFINITY) {
        vt_quat low;
        if (lowered_spine3(P, head_pos, s3r, local[P->neck.joints[0]], w->max_y, &low)) {
            s3r = low;
            s3p = spine3_from_head(P, head_pos, s3r, local[P->neck.joints[0]]);
            status |= VT_UB_LOWERED;
        }
    }
    memcpy(net, local, sizeof net);
    /* assemble.refine */
    w->ccd[0] = refine_chain(&P->neck, s3p, s3r, local, head_pos, tol, max_iter, &w->residual[0]);
    vt_quat hh = heading(P, vt_q(w->hmd_rot));   /* assemble.device_targets: the swivel's frame */
    for (int s = 0; s < 2; s++) {
        int r = refine_chain(&P->arm[s], s3p, s3r, local, wrist_pos[s], tol, max_iter, &w->residual[1 + s]);
        w->ccd[1 + s] = r;
        if (P->swivel_shrink > 0.0) {   /* assemble.refine: the arm's swivel from the hand */
            const vt_chain *c = &P->arm[s];
            vt_quat l[VT_CCD_MAX_K];
            for (int i = 0; i < c->k; i++) l[i] = local[c->joints[i]];
            local[c->joints[1]] = swivel_arm(P, c, s3p, s3r, l, wrist_rot[s], hh, P->swivel_prior[s],
                                             P->swivel_w[s]);
        }
        if (!(r & VT_CCD_REACHABLE)) status |= s == 0 ? VT_UB_UNREACHABLE_L : VT_UB_UNREACHABLE_R;
        else if (!(r & VT_CCD_CONVERGED)) status |= s == 0 ? VT_UB_NOT_CONVERGED_L : VT_UB_NOT_CONVERGED_R;
    }
    finish(P, s3p, s3r, local, head_rot, wrist_rot);
    int finite = isfinite(s3p.x) && isfinite(s3p.y) && isfinite(s3p.z);
    for (int j = 0; j < NJ && finite; j++)
        finite = isfinite(local[j].x) && isfinite(local[j].y) && isfinite(local[j].z) && isfinite(local[j].w);
    if (!finite) return status | VT_UB_NONFINITE;
    /* the record (UpperBodySolver.solve) */
    vt_vec root = vt_sub(s3p, vt_rotate(s3r, vt_v(P->lift)));
    local[0] = s3r;
    local[P->spine3] = VT_IDENTITY;
    float quats[NJ][4];
    for (int j = 0; j < NJ; j++) {
        vt_quat q = local[j];
        if (q.w < 0.0) q = vt_quat4(-q.x, -q.y, -q.z, -q.w);
        quats[j][0] = (float)q.x; quats[j][1] = (float)q.y; quats[j][2] = (float)q.z; quats[j][3] = (float)q.w;
    }
    uint8_t src[NJ];
    memcpy(src, P->src_template, sizeof src);
    const vt_chain *chains[3] = {&P->neck, &P->arm[0], &P->arm[1]};
    for (int c = 0; c < 3; c++)
        for (int i = 0; i < chains[c]->k; i++) {
            int j = chains[c]->joints[i];
            vt_quat a = local[j], b = net[j];
            double d = a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w;   /* np.sum over 4: in order */
            src[j] = fabs(d) < P->cos_half_changed ? P->src_ccd : P->src_learned;
        }
    uint32_t flags = w->flags;
    if (status & VT_UB_UNREACHABLE_L) flags |= P->flag_out_of_reach[0];
    if (status & VT_UB_UNREACHABLE_R) flags |= P->flag_out_of_reach[1];
    double rootd[3] = {root.x, root.y, root.z};
    memcpy(rec + P->pose_t, &w->t, sizeof w->t);
    memcpy(rec + P->pose_root, rootd, sizeof rootd);
    memcpy(rec + P->pose_quats, quats, sizeof quats);
    memcpy(rec + P->pose_valid, P->valid_template, NJ);
    memcpy(rec + P->pose_flags, &flags, sizeof flags);
    memcpy(rec + P->pose_src, src, sizeof src);
    memcpy(rec + P->pose_conf, P->conf_template, sizeof P->conf_template);
    if (last) memcpy(last, rec, (size_t)P->pose_size);
    return status;
}
