/* One SQP step of the RTI backend in C: evaluate the CasADi-generated stage data, build the
 * OCP-structured QP, solve it with HPIPM (shipped in the casadi wheel), return the step.
 *
 * morph_gym.nmpc.solvers compiles this file together with the generated code of `rti_qp_data`
 * (appended before it) into one cached shared library, so a solve makes no Python round trip
 * through CasADi matrices (CasADi's own hpipm plugin also prints the whole QP and allocates its
 * workspace on every call, ~100 ms a solve).
 *
 *   min  sum_k 1/2 [dx;du]' [Q S'; S R] [dx;du] + q'dx + r'du
 *   s.t. dx_{k+1} = A_k dx_k + B_k du_k + b_k,   dx_0 = 0,   u_lb - u_k <= du_k <= u_ub - u_k,
 *        g_lb - g_k <= C_k dx_k + D_k du_k <= g_ub - g_k   (only the rows in use at stage k)
 *
 * Rows of g: nr rate rows (stages 0..N-1), then nG geometry rows (stages 1..N). A geometry row
 * whose residual at the linearisation point is below -screen (satisfied with that much room: the
 * vehicle is far from the wall, or the row is the unused z-row of a circular opening) cannot become
 * active within one SQP step and is left out of the QP; that makes each interior-point iteration
 * several times cheaper. Rows are re-screened at every linearisation point.
 *
 * With soft > 0 every geometry row gets a slack with the exact-penalty weight `soft` (linear) and
 * `soft2` (quadratic), so the QP is feasible from any state (a plan that must clip the rim says so
 * through its slack instead of failing); the rate rows and input bounds stay hard.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hpipm_d_ocp_qp.h"
#include "hpipm_d_ocp_qp_dim.h"
#include "hpipm_d_ocp_qp_ipm.h"
#include "hpipm_d_ocp_qp_sol.h"

int rti_qp_data(const double **arg, double **res, long long int *iw, double *w, int mem);
int rti_qp_data_work(long long int *sz_arg, long long int *sz_res, long long int *sz_iw,
                     long long int *sz_w);

#define MORPH_BIG 1.0e8

typedef struct {
    int N, nx, nu, nr, nG, ng, mode, iter_max, warm_start;
    double tol, mu0, soft, soft2;
    double *Zs, *zs, *zero_s;
    int *idxs;
    const double **cas_arg;
    double **cas_res;
    long long int *iw;
    double *w;
    double *A, *B, *b, *Q, *S, *R, *q, *r, *C, *D, *g;    /* Q, q, C, g: N+1 stages */
    double *g_lb, *g_ub, *u_lb, *u_ub;
    double *Cc, *Dc, *lgc, *ugc, *lbu, *ubu, *zero, *buf;   /* compacted stage data */
    int *idxbx, *idxbu, *nx_v, *nu_v, *nbx_v, *nbu_v, *ng_v, *ng_prev, *ns_v, *row;
    /* HPIPM's structures, rebuilt only when the rows per stage change */
    struct d_ocp_qp_dim dim;
    struct d_ocp_qp qp;
    struct d_ocp_qp_sol sol;
    struct d_ocp_qp_ipm_arg arg;
    struct d_ocp_qp_ipm_ws ws;
    void *mem_dim, *mem, *mem_ws;
    size_t mem_cap, ws_cap;       /* bytes allocated for mem, mem_ws */
    int built;
} morph_rti;

static void *take(char **p, size_t n) {
    void *out = *p;
    *p += (n + 63) / 64 * 64;
    return out;
}

static void build(morph_rti *h);

void *morph_rti_create(int N, int nx, int nu, int nr, int nG, int mode, int iter_max,
                       double tol, double mu0, int warm_start, double soft, double soft2,
                       const double *g_lb, const double *g_ub, const double *u_lb,
                       const double *u_ub) {
    morph_rti *h = calloc(1, sizeof(morph_rti));
    long long int sz_arg, sz_res, sz_iw, sz_w;
    int ng = nr + nG, i;
    h->N = N; h->nx = nx; h->nu = nu; h->nr = nr; h->nG = nG; h->ng = ng;
    h->mode = mode; h->iter_max = iter_max; h->tol = tol; h->mu0 = mu0;
    h->warm_start = warm_start;
    h->soft = soft; h->soft2 = soft2;
    rti_qp_data_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    h->cas_arg = calloc(sz_arg > 3 ? sz_arg : 3, sizeof(double *));
    h->cas_res = calloc(sz_res > 15 ? sz_res : 15, sizeof(double *));
    h->iw = calloc(sz_iw + 1, sizeof(long long int));
    h->w = calloc(sz_w + 1, sizeof(double));
#define ALLOC(f, n) h->f = calloc((n), sizeof(double))
    ALLOC(A, N * nx * nx); ALLOC(B, N * nx * nu); ALLOC(b, N * nx);
    ALLOC(Q, (N + 1) * nx * nx); ALLOC(S, N * nu * nx); ALLOC(R, N * nu * nu);
    ALLOC(q, (N + 1) * nx); ALLOC(r, N * nu); ALLOC(C, (N + 1) * ng * nx);
    ALLOC(D, N * ng * nu); ALLOC(g, (N + 1) * ng);
    ALLOC(g_lb, ng); ALLOC(g_ub, ng); ALLOC(u_lb, nu); ALLOC(u_ub, nu);
    ALLOC(Cc, (N + 1) * ng * nx); ALLOC(Dc, (N + 1) * ng * nu); ALLOC(lgc, (N + 1) * ng);
    ALLOC(ugc, (N + 1) * ng); ALLOC(lbu, N * nu); ALLOC(ubu, N * nu); ALLOC(zero, nx);
    ALLOC(buf, 2 * ng); ALLOC(Zs, ng); ALLOC(zs, ng); ALLOC(zero_s, ng);
#undef ALLOC
    for (i = 0; i < ng; i++) { h->Zs[i] = soft2; h->zs[i] = soft; }
    h->idxs = malloc((ng > 0 ? ng : 1) * sizeof(int));
    memcpy(h->g_lb, g_lb, ng * sizeof(double));
    memcpy(h->g_ub, g_ub, ng * sizeof(double));
    memcpy(h->u_lb, u_lb, nu * sizeof(double));
    memcpy(h->u_ub, u_ub, nu * sizeof(double));
    h->idxbx = malloc(nx * sizeof(int));
    h->idxbu = malloc(nu * sizeof(int));
    for (i = 0; i < nx; i++) h->idxbx[i] = i;
    for (i = 0; i < nu; i++) h->idxbu[i] = i;
    h->nx_v = malloc((N + 1) * sizeof(int)); h->nu_v = malloc((N + 1) * sizeof(int));
    h->nbx_v = malloc((N + 1) * sizeof(int)); h->nbu_v = malloc((N + 1) * sizeof(int));
    h->ng_v = malloc((N + 1) * sizeof(int)); h->ns_v = calloc(N + 1, sizeof(int));
    h->ng_prev = calloc(N + 1, sizeof(int));
    h->mem_dim = malloc(d_ocp_qp_dim_memsize(N));
    h->mem = NULL;
    h->mem_ws = NULL;
    h->row = malloc((N + 1) * ng * sizeof(int));
    for (i = 0; i <= N; i++) {
        h->nx_v[i] = nx; h->nu_v[i] = i < N ? nu : 0; h->nbx_v[i] = i == 0 ? nx : 0;
        h->nbu_v[i] = i < N ? nu : 0;
        /* every row in use: the largest QP, whose buffers every later build fits into */
        h->ng_v[i] = (i < N ? nr : 0) + (i > 0 ? nG : 0);
        h->ns_v[i] = soft > 0 && i > 0 ? nG : 0;
    }
    build(h);
    /* map the pages now rather than inside a control step */
    memset(h->mem, 0, h->mem_cap);
    memset(h->mem_ws, 0, h->ws_cap);
    h->built = 0;
    return h;
}

void morph_rti_free(void *p) {
    morph_rti *h = p;
    if (!h) return;
    free(h->cas_arg); free(h->cas_res); free(h->iw); free(h->w);
    free(h->A); free(h->B); free(h->b); free(h->Q); free(h->S); free(h->R); free(h->q);
    free(h->r); free(h->C); free(h->D); free(h->g); free(h->g_lb); free(h->g_ub);
    free(h->u_lb); free(h->u_ub); free(h->Cc); free(h->Dc); free(h->lgc); free(h->ugc);
    free(h->lbu); free(h->ubu); free(h->zero); free(h->buf); free(h->idxbx); free(h->idxbu);
    free(h->nx_v); free(h->nu_v); free(h->nbx_v); free(h->nbu_v); free(h->ng_v); free(h->ns_v);
    free(h->Zs); free(h->zs); free(h->zero_s); free(h->idxs);
    free(h->row); free(h->ng_prev); free(h->mem_dim); free(h->mem); free(h->mem_ws);
    free(h);
}

static double clip(double v) { return v > MORPH_BIG ? MORPH_BIG : (v < -MORPH_BIG ? -MORPH_BIG : v); }

/* A buffer of at least n bytes: p itself while its capacity suffices (no allocation, and its
 * pages are already mapped), else a fresh one (the contents are not kept). */
static void *reserve(void *p, size_t *cap, size_t n) {
    if (n <= *cap) return p;
    free(p);
    *cap = n;
    return malloc(n);
}

/* (Re)create HPIPM's dimensions, QP, solution, arguments and workspace for h->ng_v, in the
 * buffers sized at creation for every row (see morph_rti_create). */
static void build(morph_rti *h) {
    int N = h->N;
    d_ocp_qp_dim_create(N, &h->dim, h->mem_dim);
    d_ocp_qp_dim_set_all(h->nx_v, h->nu_v, h->nbx_v, h->nbu_v, h->ng_v, h->ns_v, &h->dim);
    size_t s_qp = d_ocp_qp_memsize(&h->dim), s_sol = d_ocp_qp_sol_memsize(&h->dim);
    size_t s_arg = d_ocp_qp_ipm_arg_memsize(&h->dim);
    h->mem = reserve(h->mem, &h->mem_cap, s_qp + s_sol + s_arg + 3 * 64);
    char *cur = h->mem;
    d_ocp_qp_create(&h->dim, &h->qp, take(&cur, s_qp));
    d_ocp_qp_sol_create(&h->dim, &h->sol, take(&cur, s_sol));
    d_ocp_qp_ipm_arg_create(&h->dim, &h->arg, take(&cur, s_arg));
    d_ocp_qp_ipm_arg_set_default((enum hpipm_mode)h->mode, &h->arg);
    d_ocp_qp_ipm_arg_set_iter_max(&h->iter_max, &h->arg);
    d_ocp_qp_ipm_arg_set_tol_stat(&h->tol, &h->arg);
    d_ocp_qp_ipm_arg_set_tol_eq(&h->tol, &h->arg);
    d_ocp_qp_ipm_arg_set_tol_ineq(&h->tol, &h->arg);
    d_ocp_qp_ipm_arg_set_tol_comp(&h->tol, &h->arg);
    d_ocp_qp_ipm_arg_set_mu0(&h->mu0, &h->arg);
    d_ocp_qp_ipm_arg_set_warm_start(&h->warm_start, &h->arg);
    /* the workspace's size depends on the arguments */
    h->mem_ws = reserve(h->mem_ws, &h->ws_cap, d_ocp_qp_ipm_ws_memsize(&h->dim, &h->arg));
    d_ocp_qp_ipm_ws_create(&h->dim, &h->arg, &h->ws, h->mem_ws);
    memcpy(h->ng_prev, h->ng_v, (N + 1) * sizeof(int));
    h->built = 1;
}

/* One QP at (X, U): X (N+1)*nx and U N*nu, stage-contiguous; ps the stage parameters.
 * Outputs: dX, dU (same layout), lam (N+1)*ng multipliers (0 for rows left out), *iter, and
 * *viol = max geometry residual at stages 1..N of the linearisation point (> 0: violated).
 * Returns HPIPM's status (0 solved, 1 max iterations, 2 min step, 3 NaN; 3 also for a step that
 * is not finite). A status >= 2 discards HPIPM's structures (rebuilt by the next call). */
int morph_rti_qp(void *p, const double *X, const double *U, const double *ps, double screen,
                 double *dX, double *dU, double *lam, int *iter, double *viol, int *rows_used) {
    morph_rti *h = p;
    int N = h->N, nx = h->nx, nu = h->nu, nr = h->nr, ng = h->ng, k, i, j, status;
    h->cas_arg[0] = X; h->cas_arg[1] = U; h->cas_arg[2] = ps;
    double *outs[15] = {h->A, h->B, h->b, h->Q, h->S, h->R, h->q, h->r, h->C, h->D, h->g,
                        h->Q + N * nx * nx, h->q + N * nx, h->C + N * ng * nx, h->g + N * ng};
    for (i = 0; i < 15; i++) h->cas_res[i] = outs[i];
    if (rti_qp_data(h->cas_arg, h->cas_res, h->iw, h->w, 0)) return -1;

    double v = -MORPH_BIG;
    for (k = 1; k <= N; k++)
        for (i = nr; i < ng; i++)
            if (h->g[k * ng + i] > v) v = h->g[k * ng + i];
    *viol = h->nG ? v : 0.0;

    /* stage row lists, compacted data */
    int off_c = 0, off_d = 0, off_g = 0;
    for (k = 0; k <= N; k++) {
        int m = 0, *rk = h->row + k * ng;
        const double *gk = h->g + k * ng;
        if (k < N) for (i = 0; i < nr; i++) rk[m++] = i;
        if (k > 0) for (i = nr; i < ng; i++) if (gk[i] > -screen) rk[m++] = i;
        h->ng_v[k] = m;
        h->ns_v[k] = h->soft > 0 ? m - (k < N ? nr : 0) : 0;
        const double *Ck = h->C + k * ng * nx, *Dk = h->D + k * ng * nu;
        for (j = 0; j < nx; j++)
            for (i = 0; i < m; i++) h->Cc[off_c + j * m + i] = Ck[j * ng + rk[i]];
        if (k < N)
            for (j = 0; j < nu; j++)
                for (i = 0; i < m; i++) h->Dc[off_d + j * m + i] = Dk[j * ng + rk[i]];
        for (i = 0; i < m; i++) {
            h->lgc[off_g + i] = clip(h->g_lb[rk[i]] - gk[rk[i]]);
            h->ugc[off_g + i] = clip(h->g_ub[rk[i]] - gk[rk[i]]);
        }
        off_c += m * nx; off_d += m * nu; off_g += m;
    }
    *rows_used = off_g;
    for (k = 0; k < N; k++)
        for (i = 0; i < nu; i++) {
            h->lbu[k * nu + i] = h->u_lb[i] - U[k * nu + i];
            h->ubu[k * nu + i] = h->u_ub[i] - U[k * nu + i];
        }

    /* ns follows from ng (the geometry rows are the soft ones): ng alone decides a rebuild */
    if (!h->built || memcmp(h->ng_v, h->ng_prev, (N + 1) * sizeof(int))) build(h);
    struct d_ocp_qp *qp = &h->qp;

    off_c = off_d = off_g = 0;
    for (k = 0; k <= N; k++) {
        int m = h->ng_v[k];
        if (k < N) {
            d_ocp_qp_set_A(k, h->A + k * nx * nx, qp);
            d_ocp_qp_set_B(k, h->B + k * nx * nu, qp);
            d_ocp_qp_set_b(k, h->b + k * nx, qp);
            d_ocp_qp_set_S(k, h->S + k * nu * nx, qp);
            d_ocp_qp_set_R(k, h->R + k * nu * nu, qp);
            d_ocp_qp_set_r(k, h->r + k * nu, qp);
            d_ocp_qp_set_idxbu(k, h->idxbu, qp);
            d_ocp_qp_set_lbu(k, h->lbu + k * nu, qp);
            d_ocp_qp_set_ubu(k, h->ubu + k * nu, qp);
            if (m) d_ocp_qp_set_D(k, h->Dc + off_d, qp);
        }
        if (k == 0) {
            d_ocp_qp_set_idxbx(0, h->idxbx, qp);
            d_ocp_qp_set_lbx(0, h->zero, qp);
            d_ocp_qp_set_ubx(0, h->zero, qp);
        }
        d_ocp_qp_set_Q(k, h->Q + k * nx * nx, qp);
        d_ocp_qp_set_q(k, h->q + k * nx, qp);
        if (m) {
            d_ocp_qp_set_C(k, h->Cc + off_c, qp);
            d_ocp_qp_set_lg(k, h->lgc + off_g, qp);
            d_ocp_qp_set_ug(k, h->ugc + off_g, qp);
        }
        int ns = h->ns_v[k];
        if (ns) {
            /* slack j softens constraint nbu + nbx + (rate rows) + j of the stage */
            int first = (k < N ? nu : 0) + (k == 0 ? nx : 0) + (m - ns);
            for (i = 0; i < ns; i++) h->idxs[i] = first + i;
            d_ocp_qp_set_idxs(k, h->idxs, qp);
            d_ocp_qp_set_Zl(k, h->Zs, qp);
            d_ocp_qp_set_Zu(k, h->Zs, qp);
            d_ocp_qp_set_zl(k, h->zs, qp);
            d_ocp_qp_set_zu(k, h->zs, qp);
            d_ocp_qp_set_lls(k, h->zero_s, qp);
            d_ocp_qp_set_lus(k, h->zero_s, qp);
        }
        off_c += m * nx; off_d += m * nu; off_g += m;
    }
    d_ocp_qp_ipm_solve(qp, &h->sol, &h->arg, &h->ws);
    d_ocp_qp_ipm_get_status(&h->ws, &status);
    d_ocp_qp_ipm_get_iter(&h->ws, iter);
    memset(lam, 0, (N + 1) * ng * sizeof(double));
    int finite = 1;
    for (k = 0; k <= N; k++) {
        int m = h->ng_v[k], *rk = h->row + k * ng;
        d_ocp_qp_sol_get_x(k, &h->sol, dX + k * nx);
        for (i = 0; i < nx; i++) finite &= isfinite(dX[k * nx + i]) != 0;
        if (k < N) {
            d_ocp_qp_sol_get_u(k, &h->sol, dU + k * nu);
            for (i = 0; i < nu; i++) finite &= isfinite(dU[k * nu + i]) != 0;
        }
        if (m) {
            d_ocp_qp_sol_get_lam_lg(k, &h->sol, h->buf);
            d_ocp_qp_sol_get_lam_ug(k, &h->sol, h->buf + m);
            for (i = 0; i < m; i++) lam[k * ng + rk[i]] = h->buf[m + i] - h->buf[i];
        }
    }
    if (!finite && status < 2) status = 3;
    /* HPIPM's IPM workspace carries state from one solve to the next, and after a QP that went
     * NaN that state makes every later QP of the same dimensions fail too (re-creating the
     * workspace clears it): a failed QP therefore leaves nothing behind, the next call rebuilds
     * the dimensions, QP, solution, arguments and workspace from scratch */
    if (status >= 2) h->built = 0;
    return status;
}
