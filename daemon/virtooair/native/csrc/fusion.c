/* compose_upper, the camera pelvis tilt and the camera filter of the fusion stage, in C.
 *
 *   vt_fusion_compose_upper                       fusion/compose.py compose_upper (learned upper body)
 *   hips_to_spine3 / vt_fusion_pelvis_toward      fusion/pelvis.py hips_to_spine3, pelvis_toward
 *   vt_fusion_predict_at / _update                fusion/predict.py RotationPredictor.at, add
 *   from_rotvec / to_rotvec                       core/quat.py from_rotvec, to_rotvec
 */
#include "fusion.h"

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

/* ---- fusion/predict.py RotationPredictor ------------------------------------------------ */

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
