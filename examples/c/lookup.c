/* Force-table lookups in C with the netCDF C library: the rule a pbgrid table file
 * carries in its interpolation_* attributes (docs/lookup.md), implemented from scratch.
 *
 *     cc -O2 -o lookup lookup.c $(nc-config --cflags --libs) -lm
 *     echo "10 1 30 4" | ./lookup default.nc        # length gap angle value [thickness]
 *
 * Reads queries from standard input, one per line (dimensionless: Debye lengths, degrees,
 * the surface potential or charge), and prints for each the five outputs of
 * pbgrid's ForceTable.force: F_total F_osmotic F_maxwell x_center moment. Queries must
 * lie inside the table (this example does not extrapolate) and the table must be
 * complete (a missing entry changes the slopes of rule version 2 near it). A C++ DEM code
 * (LIGGGHTS, YADE, MercuryDPM) can take `table_load` and `table_lookup` as they are.
 */
#include <math.h>
#include <netcdf.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAXDIM 5
#define MAXNODES 64
#define NPARAM 5 /* length, gap, angle, surface value, thickness */

enum { LINEAR, LOG, RECIPROCAL, ASINH };

typedef struct {
    int ndim;
    int param[MAXDIM];     /* which parameter each dimension holds */
    size_t size[MAXDIM];
    double *nodes[MAXDIM];
    int transform[MAXDIM];
    double scale[MAXDIM];  /* of an asinh coordinate */
    int order[MAXDIM];     /* 1 linear, 3 cubic */
    int version;           /* of the rule: order 3 is the cubic Hermite (1) or spline (2) */
    double *slopes[MAXDIM];  /* n x n: nodal slopes of the axis' cubic, m = S f */
    double fixed[NPARAM];  /* value of a parameter that is not a dimension (NAN: none) */
    double force_scale;
    double *q0, *q1, *q2;  /* asinh(F/a), F_maxwell/F, x_center/length at the nodes */
} Table;

static void fail(const char *what, int status) {
    if (status)
        fprintf(stderr, "lookup: %s: %s\n", what, nc_strerror(status));
    else
        fprintf(stderr, "lookup: %s\n", what);
    exit(1);
}

static char *text_attribute(int nc, const char *name) {
    size_t n;
    int status = nc_inq_attlen(nc, NC_GLOBAL, name, &n);
    if (status) fail(name, status);
    char *s = calloc(n + 1, 1);
    if ((status = nc_get_att_text(nc, NC_GLOBAL, name, s))) fail(name, status);
    return s;
}

static int parameter_index(const char *name, const char *surface) {
    if (!strcmp(name, "length")) return 0;
    if (!strcmp(name, "gap")) return 1;
    if (!strcmp(name, "angle")) return 2;
    if (!strcmp(name, surface)) return 3;
    if (!strcmp(name, "thickness")) return 4;
    return -1;
}

static double coordinate(double x, int kind, double scale) {
    switch (kind) {
    case LOG: return log(x);
    case RECIPROCAL: return 1.0 / x;
    case ASINH: return asinh(x / scale);
    default: return x;
    }
}

static void axis_slopes(Table *t, int d);

static void table_load(const char *path, Table *t) {
    int nc, status, varid;
    if ((status = nc_open(path, NC_NOWRITE, &nc))) fail(path, status);
    int version;
    if (nc_get_att_int(nc, NC_GLOBAL, "interpolation_version", &version)
        || (version != 1 && version != 2))
        fail("no interpolation rule of version 1 or 2 in the file (interpolation_* "
             "attributes; 'pbgrid table validate' writes them)", 0);
    t->version = version;
    char *surface = text_attribute(nc, "surface");
    char *axes = text_attribute(nc, "interpolation_axes");
    char *transforms = text_attribute(nc, "interpolation_transforms");
    int orders[MAXDIM];
    double scales[MAXDIM];
    if ((status = nc_get_att_int(nc, NC_GLOBAL, "interpolation_orders", orders)))
        fail("interpolation_orders", status);
    if ((status = nc_get_att_double(nc, NC_GLOBAL, "interpolation_coordinate_scales", scales)))
        fail("interpolation_coordinate_scales", status);
    if ((status = nc_get_att_double(nc, NC_GLOBAL, "interpolation_force_scale",
                                    &t->force_scale)))
        fail("interpolation_force_scale", status);
    const char *names[] = {"length", "gap", "angle", surface, "thickness"};
    for (int p = 0; p < NPARAM; p++) {
        t->fixed[p] = NAN;
        int ndims;
        if (nc_inq_varid(nc, names[p], &varid) == NC_NOERR
            && nc_inq_varndims(nc, varid, &ndims) == NC_NOERR && ndims == 0)
            nc_get_var_double(nc, varid, &t->fixed[p]);
    }
    t->ndim = 0;
    size_t total = 1;
    char *axes_at = NULL, *kinds_at = NULL;
    char *axis = strtok_r(axes, " ", &axes_at);
    char *kind = strtok_r(transforms, " ", &kinds_at);
    while (axis && kind) {
        if (t->ndim == MAXDIM) fail("more than five axes", 0);
        int d = t->ndim++, dimid;
        t->param[d] = parameter_index(axis, surface);
        if ((status = nc_inq_dimid(nc, axis, &dimid))) fail(axis, status);
        nc_inq_dimlen(nc, dimid, &t->size[d]);
        if (t->size[d] > MAXNODES) fail("an axis has more nodes than MAXNODES", 0);
        t->nodes[d] = malloc(t->size[d] * sizeof(double));
        if ((status = nc_inq_varid(nc, axis, &varid))) fail(axis, status);
        nc_get_var_double(nc, varid, t->nodes[d]);
        t->transform[d] = !strcmp(kind, "log") ? LOG : !strcmp(kind, "reciprocal")
                          ? RECIPROCAL : !strcmp(kind, "asinh") ? ASINH : LINEAR;
        t->order[d] = orders[d];
        t->scale[d] = scales[d];
        axis_slopes(t, d);
        total *= t->size[d];
        axis = strtok_r(NULL, " ", &axes_at);
        kind = strtok_r(NULL, " ", &kinds_at);
    }
    double *F = malloc(total * sizeof(double)), *Fm = malloc(total * sizeof(double));
    double *xc = malloc(total * sizeof(double));
    const char *vars[] = {"F_total", "F_maxwell", "x_center"};
    double *into[] = {F, Fm, xc};
    for (int k = 0; k < 3; k++) {
        if ((status = nc_inq_varid(nc, vars[k], &varid))) fail(vars[k], status);
        if ((status = nc_get_var_double(nc, varid, into[k]))) fail(vars[k], status);
    }
    nc_close(nc);
    t->q0 = malloc(total * sizeof(double));
    t->q1 = malloc(total * sizeof(double));
    t->q2 = malloc(total * sizeof(double));
    for (size_t i = 0; i < total; i++) {
        /* The length at node i: from its index along the length axis, or fixed. */
        double L = t->fixed[0];
        size_t rest = i;
        for (int d = t->ndim - 1; d >= 0; d--) {
            if (t->param[d] == 0) L = t->nodes[d][rest % t->size[d]];
            rest /= t->size[d];
        }
        t->q0[i] = asinh(F[i] / t->force_scale);
        t->q1[i] = Fm[i] / F[i];
        t->q2[i] = xc[i] / L;
    }
    free(F); free(Fm); free(xc); free(surface); free(axes); free(transforms);
}

/* Weight of node j in the derivative at X[k] of the quadratic through nodes k0..k0+2. */
static double slope_weight(const double *X, size_t n, size_t k, size_t j) {
    size_t k0 = k == 0 ? 0 : k - 1;
    if (k0 > n - 3) k0 = n - 3;
    if (j < k0 || j > k0 + 2) return 0.0;
    double a = X[k0], b = X[k0 + 1], c = X[k0 + 2], x = X[k];
    if (j == k0) return ((x - b) + (x - c)) / ((a - b) * (a - c));
    if (j == k0 + 1) return ((x - a) + (x - c)) / ((b - a) * (b - c));
    return ((x - a) + (x - b)) / ((c - a) * (c - b));
}

/* S (n x n, row k: the weights of the nodes in the slope at node k) of the not-a-knot
 * cubic spline through n >= 4 nodes at coordinates X: in Hermite form, continuity of the
 * second derivative at the interior nodes and of the third at nodes 1 and n-2 give
 * M m = R f, solved here by Gaussian elimination with partial pivoting. */
static void spline_slopes(const double *X, size_t n, double *S) {
    double M[MAXNODES][MAXNODES], R[MAXNODES][MAXNODES], H[MAXNODES];
    for (size_t k = 0; k + 1 < n; k++) H[k] = X[k + 1] - X[k];
    for (size_t i = 0; i < n; i++)
        for (size_t j = 0; j < n; j++) M[i][j] = R[i][j] = 0.0;
    for (size_t k = 1; k + 1 < n; k++) {   /* 3 (a delta_k-1 + b delta_k) */
        double a = 1.0 / H[k - 1], b = 1.0 / H[k];
        M[k][k - 1] = a; M[k][k] = 2.0 * (a + b); M[k][k + 1] = b;
        R[k][k - 1] -= 3.0 * a / H[k - 1]; R[k][k] += 3.0 * a / H[k - 1];
        R[k][k] -= 3.0 * b / H[k]; R[k][k + 1] += 3.0 * b / H[k];
    }
    size_t rows[2] = {0, n - 1}, left[2] = {0, n - 3}, right[2] = {1, n - 2};
    for (int e = 0; e < 2; e++) {   /* (m_k + m_k+1 - 2 delta_k) / H_k^2 on both cells */
        size_t r = rows[e], k = left[e], j = right[e];
        double a = 1.0 / (H[k] * H[k]), b = 1.0 / (H[j] * H[j]);
        M[r][k] += a; M[r][k + 1] += a; M[r][j] -= b; M[r][j + 1] -= b;
        R[r][k] -= 2.0 * a / H[k]; R[r][k + 1] += 2.0 * a / H[k];
        R[r][j] += 2.0 * b / H[j]; R[r][j + 1] -= 2.0 * b / H[j];
    }
    for (size_t c = 0; c < n; c++) {
        size_t p = c;
        for (size_t i = c + 1; i < n; i++)
            if (fabs(M[i][c]) > fabs(M[p][c])) p = i;
        for (size_t j = 0; j < n; j++) {
            double x = M[c][j]; M[c][j] = M[p][j]; M[p][j] = x;
            x = R[c][j]; R[c][j] = R[p][j]; R[p][j] = x;
        }
        for (size_t i = c + 1; i < n; i++) {
            double f = M[i][c] / M[c][c];
            for (size_t j = c; j < n; j++) M[i][j] -= f * M[c][j];
            for (size_t j = 0; j < n; j++) R[i][j] -= f * R[c][j];
        }
    }
    for (size_t i = n; i-- > 0;)
        for (size_t j = 0; j < n; j++) {
            double x = R[i][j];
            for (size_t k = i + 1; k < n; k++) x -= M[i][k] * S[k * n + j];
            S[i * n + j] = x / M[i][i];
        }
}

/* The nodal slope matrix of dimension d: the spline's (version 2, four nodes or more),
 * else the three-point slopes. */
static void axis_slopes(Table *t, int d) {
    size_t n = t->size[d];
    double X[MAXNODES];
    for (size_t j = 0; j < n; j++) X[j] = coordinate(t->nodes[d][j], t->transform[d], t->scale[d]);
    t->slopes[d] = calloc(n * n, sizeof(double));
    if (n < 3) return;   /* linear */
    if (t->version == 2 && n >= 4) {
        spline_slopes(X, n, t->slopes[d]);
        return;
    }
    for (size_t k = 0; k < n; k++)
        for (size_t j = 0; j < n; j++) t->slopes[d][k * n + j] = slope_weight(X, n, k, j);
}

/* Weights w[0..n-1] of the nodes of one dimension at x (dense, for clarity). */
static void weights(const Table *t, int d, double x, int order, double *w) {
    size_t n = t->size[d];
    const double *nodes = t->nodes[d];
    for (size_t j = 0; j < n; j++) w[j] = 0.0;
    if (n == 1) { w[0] = 1.0; return; }
    size_t i = 0;
    while (i + 2 < n && nodes[i + 1] <= x) i++;   /* cell: nodes[i] <= x <= nodes[i+1] */
    double Xi = coordinate(nodes[i], t->transform[d], t->scale[d]);
    double H = coordinate(nodes[i + 1], t->transform[d], t->scale[d]) - Xi;
    double s = (coordinate(x, t->transform[d], t->scale[d]) - Xi) / H;
    if (order == 1 || n == 2) { w[i] = 1.0 - s; w[i + 1] = s; return; }
    double h00 = (1 + 2 * s) * (1 - s) * (1 - s), h01 = s * s * (3 - 2 * s);
    double h10 = s * (1 - s) * (1 - s), h11 = s * s * (s - 1);
    const double *S = t->slopes[d];
    w[i] += h00;
    w[i + 1] += h01;
    for (size_t j = 0; j < n; j++)
        w[j] += H * (h10 * S[i * n + j] + h11 * S[(i + 1) * n + j]);
}

/* The tensor product of the dimensions' weights applied to q (nodes in C order). */
static double contract(const Table *t, double w[MAXDIM][MAXNODES], const double *q) {
    size_t index[MAXDIM] = {0}, total = 1;
    for (int d = 0; d < t->ndim; d++) total *= t->size[d];
    double sum = 0.0;
    for (size_t flat = 0; flat < total; flat++) {
        double weight = 1.0;
        for (int d = 0; d < t->ndim && weight != 0.0; d++) weight *= w[d][index[d]];
        if (weight != 0.0) sum += weight * q[flat];
        for (int d = t->ndim - 1; d >= 0; d--) {   /* next C-order index */
            if (++index[d] < t->size[d]) break;
            index[d] = 0;
        }
    }
    return sum;
}

/* out: F_total F_osmotic F_maxwell x_center moment; returns 0, or 1 outside the table. */
static int table_lookup(const Table *t, const double query[NPARAM], double out[5]) {
    double x[NPARAM];
    for (int p = 0; p < NPARAM; p++) x[p] = isnan(t->fixed[p]) ? query[p] : t->fixed[p];
    x[3] = fabs(query[3]);   /* F(-u0) = F(u0) */
    double w[MAXDIM][MAXNODES], wl[MAXDIM][MAXNODES];
    for (int d = 0; d < t->ndim; d++) {
        double v = x[t->param[d]];
        if (v < t->nodes[d][0] || v > t->nodes[d][t->size[d] - 1]) return 1;
        weights(t, d, v, t->order[d], w[d]);
        weights(t, d, v, 1, wl[d]);   /* the Maxwell share is multilinear */
    }
    double F = t->force_scale * sinh(contract(t, w, t->q0));
    double Fm = contract(t, wl, t->q1) * F;
    double xc = contract(t, w, t->q2) * x[0];
    double half = x[2] * (3.14159265358979323846 / 360.0);   /* radians / 2 */
    double thickness = isnan(x[4]) ? 0.0 : x[4];
    double centroid = 0.5 * (x[0] * cos(half) - thickness * sin(half));
    out[0] = F;
    out[1] = F - Fm;
    out[2] = Fm;
    out[3] = xc;
    out[4] = (xc - centroid) * F;
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s TABLE.nc < queries (length gap angle value [thickness])\n",
                argv[0]);
        return 2;
    }
    Table t;
    table_load(argv[1], &t);
    char line[512];
    int bad = 0;
    while (fgets(line, sizeof line, stdin)) {
        double q[NPARAM] = {NAN, NAN, NAN, NAN, NAN}, out[5];
        int n = sscanf(line, "%lf %lf %lf %lf %lf", &q[0], &q[1], &q[2], &q[3], &q[4]);
        if (n < 4) continue;
        if (table_lookup(&t, q, out)) {
            printf("out of range\n");
            bad = 1;
            continue;
        }
        printf("%.17g %.17g %.17g %.17g %.17g\n", out[0], out[1], out[2], out[3], out[4]);
    }
    return bad;
}
