/* The usage example of include/clscatter.h and README.md as a program: every
 * code line of those two examples is in here, in the same order
 * (tests/check_consumer.cmake checks it), so the examples compile and run.
 *
 *   consumer [WIDTH HEIGHT PASSES]
 *
 * renders the built-in cloud to cloud.png in the current folder with the
 * library's defaults; the arguments make a small, quick image for the tests. */
#include <clscatter.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv)
{
    if (argc != 1 && argc != 4) {
        fprintf(stderr, "usage: consumer [WIDTH HEIGHT PASSES]\n");
        return 2;
    }
    /* the header this was compiled with against the library linked */
    if (strcmp(cls_version(), CLS_VERSION)) {
        fprintf(stderr, "consumer: header %s, library %s\n", CLS_VERSION, cls_version());
        return 1;
    }
    printf("clscatter %s\n", cls_version());

    cls_status s;
    cls_context *ctx;  cls_context_options copt = {0};
    if (cls_context_create(&copt, &ctx) != CLS_OK) puts(cls_last_error());
    if (!ctx)
        return 1;

    cls_scene *scene;  cls_scene_create(&scene);
    s = cls_scene_add_default_cloud(scene);

    cls_points *pts = NULL;   cls_points_options popt = {0};
    if (s == CLS_OK) s = cls_points_create(scene, &popt, &pts);

    cls_solve_options sopt = {0};
    if (argc == 4) sopt.passes = atoi(argv[3]);
    if (s == CLS_OK) s = cls_solve(ctx, pts, &sopt, NULL);

    cls_render_options ropt = {0};  cls_image *img = NULL;
    if (argc == 4) { ropt.width = atoi(argv[1]); ropt.height = atoi(argv[2]); }
    if (s == CLS_OK) s = cls_render(ctx, pts, &ropt, &img, NULL);
    if (s == CLS_OK) s = cls_image_write(img, "cloud.png", NULL);

    if (s != CLS_OK)
        fprintf(stderr, "consumer: %s: %s\n", cls_status_string(s), cls_last_error());
    else
        printf("wrote cloud.png, %dx%d, %zu points\n", cls_image_width(img),
               cls_image_height(img), cls_points_count(pts));
    cls_image_destroy(img); cls_points_destroy(pts);
    cls_scene_destroy(scene); cls_context_destroy(ctx);
    return s == CLS_OK ? 0 : 1;
}
