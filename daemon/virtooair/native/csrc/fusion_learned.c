/* The learned lower body inside the fusion frame, in C: its inputs, the decode and attach of
 * its output, and the rest of the fuser's frame (pelvis, spine, root, grounding, flags).
 *
 *   six_d / heading / devices / window_push       lower_body/live.py six_d, heading, devices, Window.push
 *   camera_features                               lower_body/live.py Camera.features, absent
 *   vt_fusion_inputs                              fusion/learned_legs.py LearnedLegs.inputs (+ the torso
 *                                                 of fusion/lower_body.py LowerBodyFuser.__call__)
 *   toward / scaled_tilt / decode / attach        fusion/learned_legs.py _toward, scaled_tilt, step, attach
 *   row_slerp                                     core/quat.py slerp (one row)
 *   vt_fusion_learned_frame                       fusion/lower_body.py LowerBodyFuser.__call__ from the
 *                                                 learned step on (no driving trackers, one view), with
 *                                                 fusion/stance.py LossBlend.__call__'s weights
 */
#include "fusion.h"

static const int LEG[8] = {1, 2, 4, 5, 7, 8, 10, 11};          /* smpl.LOWER_BODY */
static const int PARENTS[NJ] = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};
static const int NEEDED[] = {3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21};  /* live._NEEDED[1:] */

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
    /* features.window_floor: the model never sees the headset lower than head_min_m over the floor */
    double fy = hp.y - P->head_min_m < P->window_floor_y ? hp.y - P->head_min_m : P->window_floor_y;
    vt_vec o = vt_vec3(hp.x, fy, hp.z);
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
        vt_q_store(x + CAMERA_FEATURES + 4 * i,
                   cam[CAM_CONF + i] >= P->base_min_conf ? vt_canonical(q[i]) : VT_IDENTITY);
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
 * NaN = None) and ``last_good`` (8, 4); ``feet`` the GroundingState or NULL (no grounding).
 * Out: ``prev_out`` (9, 4) the new LearnedState.prev (its first row the published pelvis),
 * ``root_out``, ``quats_out`` (canonical float32), ``flags_io`` (in: the pose's flags, out: the
 * frame's).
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
    for (int i = 0; i < N_LEG; i++) {          /* either mode: the camera's joints CAMERA, lost ones LEARNED */
        int j = LEG[i];
        double seen = fresh ? track_conf[i] : 0.0;
        src[j] = (uint8_t)(cw[i] < 0.5 ? P->src_camera : P->src_learned);
        conf[j] = (1.0 - cw[i]) * seen + cw[i] * P->learned_conf;
    }
    int64_t flags = *flags_io & (gt_lower ? ~(int64_t)0 : ~P->flag_gt);
    flags |= track_flags & (P->flag_camera_ok | P->flag_person);
    if (!cw_nan && cw_max > 0)   /* a NaN max compares false */ flags |= P->flag_legs_fallback;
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
    if (s3_pos.y < P->window_floor_y) flags |= P->flag_degraded;   /* spine3 below the floor: a wrong floor */
    if (feet) {
        double contact[2] = {y[N_OUTPUTS - 2], y[N_OUTPUTS - 1]};
        if (vt_fusion_ground_quats(G, r, q, t, feet, P->learned_contact ? contact : NULL, fresh)) flags |= P->flag_grounded;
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
