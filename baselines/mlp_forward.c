/* The forward pass of a trained imitation policy (an MLP or an ensemble of same-shaped MLPs)
 * for ONE observation, compiled once per machine by baselines.inference and called through
 * ctypes. Numpy spends most of a single-observation forward pass in per-operation overhead
 * (about 2-3 us per operation here); this does the whole pass in one call.
 *
 * Layout (float32, written by baselines.inference.CompiledForward):
 *   per member, per layer l: W_l as [n_in][n_out] (row i = the weights of input i), then b_l.
 * The input is standardised (x * scale - shift), clipped to +-clip when clip > 0; the hidden
 * layers apply the activation; the members' outputs are averaged, then clipped to [-1, 1].
 * The matrix-vector products are written as axpy loops over contiguous rows so that gcc
 * vectorises them without -ffast-math (the sums keep their order: results are reproducible).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { ACT_TANH = 0, ACT_RELU = 1, ACT_ELU = 2 };

typedef struct {
    int n_members, n_layers, act, max_width;
    int *sizes;          /* n_layers + 1 widths: input, hidden..., output */
    float *params;       /* all members' weights and biases */
    float *scale, *shift, clip;
    float *h0, *h1, *acc;
} mlp_t;

/* tanh as Eigen's rational approximation (generic_fast_tanh_float): a few ulp from tanhf,
 * branch-free, so the activation loop vectorises; libm's tanhf does not. */
static inline float fast_tanh(float x) {
    const float c = 7.90531110763549805f;
    x = x < -c ? -c : (x > c ? c : x);
    const float x2 = x * x;
    float p = -2.76076847742355e-16f;
    p = p * x2 + 2.00018790482477e-13f;
    p = p * x2 + -8.60467152213735e-11f;
    p = p * x2 + 5.12229709037114e-08f;
    p = p * x2 + 1.48572235717979e-05f;
    p = p * x2 + 6.37261928875436e-04f;
    p = p * x2 + 4.89352455891786e-03f;
    p = p * x;
    float q = 1.19825839466702e-06f;
    q = q * x2 + 1.18534705686654e-04f;
    q = q * x2 + 2.26843463243900e-03f;
    q = q * x2 + 4.89352518554385e-03f;
    return p / q;
}

void *morph_mlp_create(int n_members, int n_layers, const int *sizes, const float *params,
                       long long n_params, const float *scale, const float *shift, float clip,
                       int act) {
    mlp_t *m = calloc(1, sizeof(mlp_t));
    if (!m) return NULL;
    m->n_members = n_members;
    m->n_layers = n_layers;
    m->act = act;
    m->clip = clip;
    m->sizes = malloc(sizeof(int) * (n_layers + 1));
    m->params = malloc(sizeof(float) * n_params);
    m->scale = malloc(sizeof(float) * sizes[0]);
    m->shift = malloc(sizeof(float) * sizes[0]);
    int w = 0;
    for (int i = 0; i <= n_layers; ++i) {
        m->sizes[i] = sizes[i];
        if (sizes[i] > w) w = sizes[i];
    }
    m->max_width = w;
    m->h0 = malloc(sizeof(float) * w);
    m->h1 = malloc(sizeof(float) * w);
    m->acc = malloc(sizeof(float) * sizes[n_layers]);
    if (!m->sizes || !m->params || !m->scale || !m->shift || !m->h0 || !m->h1 || !m->acc) {
        free(m->sizes); free(m->params); free(m->scale); free(m->shift);
        free(m->h0); free(m->h1); free(m->acc); free(m);
        return NULL;
    }
    memcpy(m->params, params, sizeof(float) * n_params);
    memcpy(m->scale, scale, sizeof(float) * sizes[0]);
    memcpy(m->shift, shift, sizeof(float) * sizes[0]);
    return m;
}

void morph_mlp_free(void *handle) {
    mlp_t *m = handle;
    if (!m) return;
    free(m->sizes); free(m->params); free(m->scale); free(m->shift);
    free(m->h0); free(m->h1); free(m->acc); free(m);
}

/* y[0..n_out) = b + x[0..n_in) @ W, W stored [n_in][n_out]. (Blocking the outputs in
 * registers was measured slower here: the pass is bound by reading W, not by y.) */
static void affine(const float *restrict W, const float *restrict b, const float *restrict x,
                   float *restrict y, int n_in, int n_out) {
    memcpy(y, b, sizeof(float) * n_out);
    for (int i = 0; i < n_in; ++i) {
        const float xi = x[i];
        const float *restrict row = W + (long)i * n_out;
        for (int j = 0; j < n_out; ++j) y[j] += xi * row[j];
    }
}

static void activate(float *restrict h, int n, int act) {
    if (act == ACT_RELU) {
        for (int j = 0; j < n; ++j) h[j] = h[j] > 0.f ? h[j] : 0.f;
    } else if (act == ACT_TANH) {
        for (int j = 0; j < n; ++j) h[j] = fast_tanh(h[j]);
    } else {
        for (int j = 0; j < n; ++j) h[j] = h[j] > 0.f ? h[j] : expm1f(h[j]);
    }
}

/* out[n_out] = the policy's action for one observation x[n_in]; returns 1 (out untouched) if x
 * holds a NaN or an infinity, 0 otherwise. */
int morph_mlp_forward(void *handle, const float *x, float *out) {
    mlp_t *m = handle;
    const int n_in = m->sizes[0], n_out = m->sizes[m->n_layers];
    const float *p = m->params;
    for (int i = 0; i < n_in; ++i)
        if (!isfinite(x[i])) return 1;
    for (int j = 0; j < n_out; ++j) m->acc[j] = 0.f;
    for (int k = 0; k < m->n_members; ++k) {
        float *h = m->h0, *g = m->h1;
        for (int i = 0; i < n_in; ++i) {
            float z = x[i] * m->scale[i] - m->shift[i];
            if (m->clip > 0.f) z = z < -m->clip ? -m->clip : (z > m->clip ? m->clip : z);
            h[i] = z;
        }
        for (int l = 0; l < m->n_layers; ++l) {
            const int a = m->sizes[l], b = m->sizes[l + 1];
            affine(p, p + (long)a * b, h, g, a, b);
            p += (long)a * b + b;
            if (l < m->n_layers - 1) activate(g, b, m->act);
            float *t = h; h = g; g = t;
        }
        for (int j = 0; j < n_out; ++j) m->acc[j] += h[j];
    }
    for (int j = 0; j < n_out; ++j) {
        const float v = m->acc[j] / (float)m->n_members;
        out[j] = v < -1.f ? -1.f : (v > 1.f ? 1.f : v);
    }
    return 0;
}
