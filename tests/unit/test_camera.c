/*
 * The camera's ray and facing (engine/model/camera.c), known answers: the ray towards an
 * affine camera is its view everywhere, towards a perspective one centre − x; the facing is
 * |cos| of a normal of any length against it, either side, 1 for a zero normal.
 */
#include <geomask/model.h>

#include "harness.h"

static void test_affine(void)
{
    gm_camera c;
    memset(&c, 0, sizeof c);
    c.view[2] = 1;
    double d[3], x[3] = {3, -2, 7};
    gm_camera_ray(&c, x, d);
    CHECK(d[0] == 0 && d[1] == 0 && d[2] == 1);
    const double n[5][3] = {{0, 0, 2}, {1, 0, 0}, {1, 0, 1}, {0, 0, -3}, {0, 0, 0}};
    const double want[5] = {1, 0, sqrt(0.5), 1, 1};
    for (int i = 0; i < 5; i++)
        CHECK_NEAR(gm_camera_facing(&c, x, n[i]), want[i], 1e-15);
}

static void test_perspective(void)
{
    gm_camera c;
    memset(&c, 0, sizeof c);
    c.perspective = 1;
    c.centre[2] = 10;
    double d[3], x[3] = {10, 0, 0}, up[3] = {0, 0, 1};
    gm_camera_ray(&c, x, d);
    CHECK(d[0] == -10 && d[1] == 0 && d[2] == 10);
    CHECK_NEAR(gm_camera_facing(&c, x, up), sqrt(0.5), 1e-15);
    double o[3] = {0, 0, 0};
    CHECK_NEAR(gm_camera_facing(&c, o, up), 1, 1e-15);
    /* at the centre itself the ray is zero */
    CHECK_NEAR(gm_camera_facing(&c, c.centre, up), 1, 0);
}

GMT_MAIN(GMT_CASE(test_affine), GMT_CASE(test_perspective))
