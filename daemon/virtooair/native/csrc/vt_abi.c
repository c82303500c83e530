/* The library's own identity: the Python loader checks it before using anything else. */
#include "vt_scalar.h"

#define VT_ABI_VERSION 1

int vt_abi_version(void) { return VT_ABI_VERSION; }

/* One rotate + mul through the shared header: the smoke test that the build uses the
 * same arithmetic as core/scalar.py (tests/native). */
void vt_selftest_rotate_mul(const double *q, const double *v, const double *b, double *out_v, double *out_q) {
    vt_v_store(out_v, vt_rotate(vt_q(q), vt_v(v)));
    vt_q_store(out_q, vt_mul(vt_q(q), vt_q(b)));
}
