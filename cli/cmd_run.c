/* `geomask run`: the whole method, every artifact of SPEC section 4. */
#include <stdio.h>

#include "cli.h"
#include "job.h"

static const char usage[] =
    "usage: geomask run --mesh M --image I --constraints C.json --out DIR [options]\n"
    "\n"
    "Deforms the image onto the mesh and writes DIR/surface.ply, initial.ply, textured.obj,\n"
    "textured.mtl, texture.png, textured.ply, textured.glb and report.json. A point cloud\n"
    "(a mesh file with vertices and no faces) gets no textured.obj, .mtl or .glb: its\n"
    "textured.ply holds the points with uv, colour and normals.\n"
    "\n"
    "options (SPEC section 1 parameters):\n"
    "  --smoothness thin_plate|paper  smoothness rows of both deformations [thin_plate]\n"
    "  --solver auto|direct|multigrid  solver of both deformations [auto: multigrid, or\n"
    "                     direct below 64x64 pixels]\n"
    "  --omega W          weight of the user constraints in the final deformation [1]\n"
    "  --sigma W          weight of the matched vertices; 0 keeps the initial surface [1]\n"
    "                     (camera model: times the cosine of each one's angle to the ray)\n"
    "  --threshold T      TH = T x bounding-box diagonal x k [0.01]\n"
    "  --mismatch-ratio LO,HI  window of constraint-pair distance ratios [0.8,1.25]\n"
    "  --geodesics fmm|heat    distance method on both surfaces [fmm]\n"
    "  --heat-time F      heat method time step t = F h^2, h the mean edge length [0]\n"
    "                     (0 = automatic: F = 1 on the mesh, 8 on the image grid)\n"
    "  --image-step N     measure image geodesics on every N-th grid node and interpolate\n"
    "                     (0 = automatic: about 256x256 nodes; at most 16) [0]\n"
    "  --grid-step N      solve both deformations on every N-th grid node and interpolate\n"
    "                     (0 = automatic: about 256x256 nodes and 4 per anchor; 1 = every\n"
    "                     node) [0]\n"
    "  --no-subpixel      integer pixel matches\n"
    "  --weld             merge vertices at one position first (a mesh whose faces sit on\n"
    "                     their own copies of the corners); results keep every vertex\n"
    "  --keep-folds       keep matches lying in uv-flipped triangles (default: unmatch\n"
    "                     them; a closed mesh's far side matches the image mirror-wise)\n"
    "  --keep-outliers    keep constraints that disagree with most others (default: drop\n"
    "                     and report them; see report.json \"outlier_constraints\")\n"
    "  --model auto|geodesic|isometric|camera  how uv are found [auto]\n"
    "                     geodesic: the paper's matching; isometric: a developable mesh\n"
    "                     with the image wrapped without stretch; camera: the image is a\n"
    "                     photo of the object; auto: chosen from a test of the constraints\n"
    "                     (report.json \"model\" says which ran and why)\n"
    "  --uv-solve auto|arap|asap|none  final uv from the matches [auto]\n"
    "                     the matches as soft targets of a map without cracks; arap: as\n"
    "                     rigid as possible (the isometric model's), asap: as similar as\n"
    "                     possible, angles kept (the geodesic model's); auto: by model;\n"
    "                     none: the matches themselves (the paper's)\n"
    "  --uv-fill harmonic|none  uv of unmatched vertices in holes of the matches [harmonic]\n"
    "                     (the far side of a closed mesh stays untextured either way)\n"
    "  --outputs A,B,...  write only these of surface.ply, initial.ply, textured.obj\n"
    "                     (with textured.mtl and texture.png), textured.ply, textured.glb;\n"
    "                     relief.ply, relief.glb; report.json is always written [all]\n"
    "  --relief A         write relief.ply and relief.glb (0 = no relief) [0]\n"
    "                     the textured mesh displaced along its normals by A mean edge\n"
    "                     lengths per unit of the image's detail (luminance minus its blur)\n"
    "  --relief-scale S   the detail's high-pass scale: Gaussian sigma in pixels [8]\n"
    "  --relief-subdivide N  midpoint subdivision levels before displacing, 0..4 [0]\n"
    "  --threads N        threads of the parallel stages (0 = all cores; at most 256) [0]\n"
    "  --preview FILE.png a PNG of the textured mesh and of the deformed image (its\n"
    "                     directory must exist; DIR is created first, so DIR/x.png works)\n"
    "  --max-memory BYTES refuse the run when its memory estimate is larger (k, M, G\n"
    "                     suffixes; 0 = no check) [the memory available now]\n"
    "  --quiet            no summary line\n"
    "\n"
    "exit codes: 0 ok, 1 processing failed, 2 usage, 3 invalid input, 4 over a limit,\n"
    "5 canceled\n";

int cmd_run(int argc, char **argv)
{
    cli_job j;
    int rc = cli_job_options(&j, argc, argv, 1, usage);
    if (rc)
        return rc < 0 ? CLI_EXIT_OK : rc;
    rc = cli_job_run(&j, 0);
    cli_job_free(&j);
    return rc;
}
