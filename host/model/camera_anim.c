/* The scene camera's animation: glTF node animation (translation, rotation,
 * scale of the camera's node and its ancestors) sampled at a time, as the
 * glTF 2.0 specification defines its interpolation (section 3.11, appendix C):
 * STEP holds a key, LINEAR interpolates (rotations by spherical linear
 * interpolation), CUBICSPLINE is the cubic Hermite spline through the keys
 * with the file's tangents scaled by the key interval. Before the first key
 * and after the last, the nearest key's value holds. */
#include "model/model.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

void cls__camera_anim_free(cls__camera_anim *a)
{
    if (!a)
        return;
    for (size_t i = 0; i < a->nchan; i++) {
        free(a->chan[i].time);
        free(a->chan[i].value);
    }
    free(a->chan);
    free(a->node);
    free(a);
}

/* The key interval of t: keys k and k+1 with u in [0, 1] between them; k+1
 * is k (u = 0) outside the keys or with a single key. */
static void interval(const cls__anim_channel *c, double t, size_t *k, double *u)
{
    if (c->n < 2 || t <= c->time[0]) {
        *k = 0;
        *u = 0;
        return;
    }
    if (t >= c->time[c->n - 1]) {
        *k = c->n - 1;
        *u = 0;
        return;
    }
    size_t lo = 0, hi = c->n - 1; /* time[lo] <= t < time[hi] */
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (c->time[mid] <= t)
            lo = mid;
        else
            hi = mid;
    }
    *k = lo;
    *u = (t - c->time[lo]) / (c->time[hi] - c->time[lo]);
}

static void normalize4(double q[4])
{
    double l = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (l > 0)
        for (int i = 0; i < 4; i++)
            q[i] /= l;
}

/* Spherical linear interpolation along the shorter arc (q and -q are the
 * same rotation). */
static void slerp(const double *a, const double *b, double u, double out[4])
{
    double d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3], s = 1;
    if (d < 0) {
        d = -d;
        s = -1;
    }
    double wa, wb;
    if (d > 1 - 1e-12) { /* nearly the same: linear is exact to rounding */
        wa = 1 - u;
        wb = u;
    } else {
        double th = acos(d), sn = sin(th);
        wa = sin((1 - u) * th) / sn;
        wb = sin(u * th) / sn;
    }
    for (int i = 0; i < 4; i++)
        out[i] = wa * a[i] + s * wb * b[i];
    normalize4(out);
}

/* The channel's value at t into out (3 or 4 components). */
static void sample(const cls__anim_channel *c, double t, double *out)
{
    const int nc = c->path == CLS__ANIM_ROTATION ? 4 : 3;
    size_t k;
    double u;
    interval(c, t, &k, &u);
    if (c->interp == CLS__ANIM_CUBICSPLINE) {
        const double *key = c->value + k * 3 * nc; /* in-tangent, value, out-tangent */
        if (u == 0) {
            memcpy(out, key + nc, nc * sizeof *out);
        } else {
            const double *next = key + 3 * nc, td = c->time[k + 1] - c->time[k];
            double u2 = u * u, u3 = u2 * u;
            for (int i = 0; i < nc; i++)
                out[i] = (2 * u3 - 3 * u2 + 1) * key[nc + i] + (u3 - 2 * u2 + u) * td * key[2 * nc + i] +
                         (-2 * u3 + 3 * u2) * next[nc + i] + (u3 - u2) * td * next[i];
        }
        if (nc == 4)
            normalize4(out);
        return;
    }
    const double *a = c->value + k * nc;
    if (c->interp == CLS__ANIM_STEP || u == 0) {
        memcpy(out, a, nc * sizeof *out);
        return;
    }
    const double *b = a + nc;
    if (nc == 4) {
        slerp(a, b, u, out);
        return;
    }
    for (int i = 0; i < nc; i++)
        out[i] = (1 - u) * a[i] + u * b[i];
}

/* Column-major T * R * S. */
static void trs_matrix(const double t[3], const double q[4], const double s[3], double m[16])
{
    const double x = q[0], y = q[1], z = q[2], w = q[3];
    const double R[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                            {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                            {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
    memset(m, 0, 16 * sizeof *m);
    for (int c = 0; c < 3; c++)
        for (int r = 0; r < 3; r++)
            m[c * 4 + r] = R[r][c] * s[c];
    for (int r = 0; r < 3; r++)
        m[12 + r] = t[r];
    m[15] = 1;
}

void cls__mat4_mul(const double a[16], const double b[16], double out[16])
{
    double r[16];
    for (int c = 0; c < 4; c++)
        for (int row = 0; row < 4; row++) {
            double s = 0;
            for (int k = 0; k < 4; k++)
                s += a[k * 4 + row] * b[c * 4 + k];
            r[c * 4 + row] = s;
        }
    memcpy(out, r, sizeof r);
}

/* m applied to a direction, normalised; 0 when it has no length. */
static int direction(const double m[16], double x, double y, double z, double out[3])
{
    for (int r = 0; r < 3; r++)
        out[r] = m[r] * x + m[4 + r] * y + m[8 + r] * z;
    double n = sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]);
    if (!(n > 0) || !isfinite(n))
        return 0;
    for (int r = 0; r < 3; r++)
        out[r] /= n;
    return 1;
}

cls_status cls__camera_anim_eval(const cls__camera_anim *a, double t, cls_camera *out)
{
    double w[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    for (size_t i = 0; i < a->nnode; i++) {
        const cls__anim_node *nd = &a->node[i];
        double local[16];
        if (nd->has_matrix) {
            memcpy(local, nd->matrix, sizeof local);
        } else {
            double tr[3], q[4], s[3];
            memcpy(tr, nd->t, sizeof tr);
            memcpy(q, nd->r, sizeof q);
            memcpy(s, nd->s, sizeof s);
            for (size_t k = 0; k < a->nchan; k++) {
                const cls__anim_channel *c = &a->chan[k];
                if (c->node == i)
                    sample(c, t, c->path == CLS__ANIM_TRANSLATION ? tr : c->path == CLS__ANIM_ROTATION ? q : s);
            }
            trs_matrix(tr, q, s, local);
        }
        cls__mat4_mul(w, local, w);
    }
    double eye[3] = {w[12], w[13], w[14]}, f[3], up[3];
    if (!isfinite(eye[0]) || !isfinite(eye[1]) || !isfinite(eye[2]) || !direction(w, 0, 0, -1, f) ||
        !direction(w, 0, 1, 0, up) || fabs(f[0] * up[0] + f[1] * up[1] + f[2] * up[2]) > 1 - 1e-9)
        return cls__fail(CLS_ERROR_GLTF,
                         "%s: at %g s the camera's world transform gives no position, forward (-Z) "
                         "or up (+Y) direction (a zero scale?)",
                         a->source, t);
    for (int k = 0; k < 3; k++) {
        out->eye[k] = eye[k];
        out->target[k] = eye[k] + f[k];
        out->up[k] = up[k];
    }
    out->yfov_deg = a->yfov_deg;
    return CLS_OK;
}

int cls_scene_camera_animation(const cls_scene *scene, double *t_start, double *t_end)
{
    if (!scene || !scene->anim)
        return 0;
    if (t_start)
        *t_start = scene->anim->t_start;
    if (t_end)
        *t_end = scene->anim->t_end;
    return 1;
}

cls_status cls_scene_camera_at(const cls_scene *scene, double time_s, cls_camera *out)
{
    if (!scene || !out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_scene_camera_at: scene or out is NULL");
    if (!scene->anim)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_scene_camera_at: the scene's camera is not animated");
    if (!isfinite(time_s))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "time_s: %g is not finite", time_s);
    return cls__camera_anim_eval(scene->anim, time_s, out);
}
