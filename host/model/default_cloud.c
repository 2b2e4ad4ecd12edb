/* The built-in cumulus: a flattened base and rising puffs, each a closed
 * icosphere. The spheres overlap; the winding-number inside test makes their
 * union one cloud. About 2.3 units wide, base near y = 0. */
#include "model/model.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct puff { double c[3], r[3]; } puff;

static const puff puffs[] = {
    {{0.00, 0.32, 0.00}, {1.15, 0.34, 0.70}},  /* flat base */
    {{-0.55, 0.58, 0.05}, {0.46, 0.44, 0.46}},
    {{0.05, 0.78, -0.05}, {0.55, 0.55, 0.52}},
    {{0.58, 0.60, 0.10}, {0.42, 0.40, 0.42}},
    {{0.15, 1.18, 0.02}, {0.36, 0.36, 0.34}},  /* the tower */
    {{-0.25, 0.55, 0.40}, {0.32, 0.30, 0.30}},
    {{0.85, 0.40, -0.20}, {0.30, 0.26, 0.30}},
    {{-0.95, 0.40, -0.10}, {0.26, 0.22, 0.26}},
};

/* Unit icosphere with `level` subdivisions: 20 * 4^level triangles. */
static double *icosphere(int level, size_t *ntri)
{
    const double t = (1.0 + sqrt(5.0)) / 2.0;
    double base[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                          {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                          {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    static const int f[20][3] = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11},
                                 {1, 5, 9}, {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                 {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8}, {3, 8, 9},
                                 {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
    size_t n = 20;
    for (int l = 0; l < level; ++l)
        n *= 4;
    double *tri = malloc(n * 9 * sizeof *tri), *tmp = malloc(n * 9 * sizeof *tmp);
    if (!tri || !tmp) {
        free(tri);
        free(tmp);
        return NULL;
    }
    for (int i = 0; i < 20; ++i)
        for (int v = 0; v < 3; ++v)
            memcpy(tri + 9 * i + 3 * v, base[f[i][v]], 3 * sizeof(double));
    size_t cur = 20;
    for (int l = 0; l < level; ++l) {
        for (size_t i = 0; i < cur; ++i) {
            const double *a = tri + 9 * i, *b = a + 3, *c = a + 6;
            double ab[3], bc[3], ca[3];
            for (int k = 0; k < 3; ++k) {
                ab[k] = 0.5 * (a[k] + b[k]);
                bc[k] = 0.5 * (b[k] + c[k]);
                ca[k] = 0.5 * (c[k] + a[k]);
            }
            const double *out[4][3] = {{a, ab, ca}, {ab, b, bc}, {ca, bc, c}, {ab, bc, ca}};
            for (int q = 0; q < 4; ++q)
                for (int v = 0; v < 3; ++v)
                    memcpy(tmp + 9 * (4 * i + q) + 3 * v, out[q][v], 3 * sizeof(double));
        }
        cur *= 4;
        double *sw = tri; tri = tmp; tmp = sw;
    }
    free(tmp);
    for (size_t i = 0; i < 3 * n; ++i) {
        double *p = tri + 3 * i, len = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        p[0] /= len; p[1] /= len; p[2] /= len;
    }
    *ntri = n;
    return tri;
}

cls_status cls_scene_add_default_cloud(cls_scene *scene)
{
    if (!scene)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_scene_add_default_cloud: NULL scene");
    size_t n;
    double *unit = icosphere(3, &n);
    double *tri = malloc(n * 9 * sizeof *tri);
    if (!unit || !tri) {
        free(unit);
        free(tri);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "default cloud: out of host memory");
    }
    cls_status s = CLS_OK;
    for (size_t p = 0; p < sizeof puffs / sizeof puffs[0] && s == CLS_OK; ++p) {
        for (size_t i = 0; i < 3 * n; ++i)
            for (int k = 0; k < 3; ++k)
                tri[3 * i + k] = puffs[p].c[k] + puffs[p].r[k] * unit[3 * i + k];
        s = cls__scene_add_mesh_d(scene, "default_cloud", tri, n);
    }
    free(unit);
    free(tri);
    return s;
}
