/* The forward pass of a trained imitation policy (an MLP or an ensemble of same-shaped MLPs)
 * for ONE observation, compiled once per machine by baselines.inference and called through
 * ctypes. Numpy spends most of a single-observation forward pass in per-operation overhead
 * (about 2-3 us per operation here); this does the whole pass in one call.
 *
 * Layout (written by baselines.inference.CompiledForward), per member, per layer l:
 *   a float32 layer: W_l as [n_in][n_out] (row i = the weights of input i), then b_l;
 *   an int8 layer (quant[l] != 0): its column scales s_l [n_out], then b_l, in the float
 *   parameters, and Q_l [n_in][n_out] in the int8 ones; the layer is y = s_l * (x @ Q_l) + b_l.
 *   Int8 weights are a quarter of the bytes: in a control loop the weights come back from the
 *   last-level cache at every call, and reading them is most of the pass.
 * The input is standardised (x * scale - shift), clipped to +-clip when clip > 0; the hidden
 * layers apply the activation; the members' outputs are averaged, then clipped to [-1, 1].
 * The matrix-vector products add the inputs' rows in input order (no -ffast-math: the sums keep
 * their order, results are reproducible), vectorised over the outputs.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { ACT_TANH = 0, ACT_RELU = 1, ACT_ELU = 2 };

typedef struct {
    int n_members, n_layers, act, max_width;
    int *sizes;          /* n_layers + 1 widths: input, hidden..., output */
    int *quant;          /* per layer: 1 if its weights are int8 */
    float *params;       /* all members' float weights, scales and biases */
    signed char *qparams;/* all members' int8 weights */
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
                       long long n_params, const signed char *qparams, long long n_qparams,
                       const int *quant, const float *scale, const float *shift, float clip,
                       int act) {
    mlp_t *m = calloc(1, sizeof(mlp_t));
    if (!m) return NULL;
    m->n_members = n_members;
    m->n_layers = n_layers;
    m->act = act;
    m->clip = clip;
    m->sizes = malloc(sizeof(int) * (n_layers + 1));
    m->quant = malloc(sizeof(int) * n_layers);
    m->params = malloc(sizeof(float) * n_params);
    m->qparams = malloc(n_qparams > 0 ? n_qparams : 1);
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
    if (!m->sizes || !m->quant || !m->params || !m->qparams || !m->scale || !m->shift || !m->h0
            || !m->h1 || !m->acc) {
        free(m->sizes); free(m->quant); free(m->params); free(m->qparams); free(m->scale);
        free(m->shift); free(m->h0); free(m->h1); free(m->acc); free(m);
        return NULL;
    }
    for (int l = 0; l < n_layers; ++l) m->quant[l] = quant[l];
    memcpy(m->params, params, sizeof(float) * n_params);
    if (n_qparams > 0) memcpy(m->qparams, qparams, n_qparams);
    memcpy(m->scale, scale, sizeof(float) * sizes[0]);
    memcpy(m->shift, shift, sizeof(float) * sizes[0]);
    return m;
}

void morph_mlp_free(void *handle) {
    mlp_t *m = handle;
    if (!m) return;
    free(m->sizes); free(m->quant); free(m->params); free(m->qparams); free(m->scale);
    free(m->shift); free(m->h0); free(m->h1); free(m->acc); free(m);
}

/* y[0..n_out) = b + x[0..n_in) @ W, W stored [n_in][n_out]: the reference loop, for any width. */
static void affine_any(const float *restrict W, const float *restrict b, const float *restrict x,
                       float *restrict y, int n_in, int n_out) {
    memcpy(y, b, sizeof(float) * n_out);
    for (int i = 0; i < n_in; ++i) {
        const float xi = x[i];
        const float *restrict row = W + (long)i * n_out;
        for (int j = 0; j < n_out; ++j) y[j] += xi * row[j];
    }
}

/* y = s * (x @ Q) + b for int8 Q [n_in][n_out]: the reference loop. */
static void affine_q_any(const signed char *restrict Q, const float *restrict s,
                         const float *restrict b, const float *restrict x, float *restrict y,
                         int n_in, int n_out) {
    for (int j = 0; j < n_out; ++j) y[j] = 0.f;
    for (int i = 0; i < n_in; ++i) {
        const float xi = x[i];
        const signed char *restrict row = Q + (long)i * n_out;
        for (int j = 0; j < n_out; ++j) y[j] += xi * (float)row[j];
    }
    for (int j = 0; j < n_out; ++j) y[j] = y[j] * s[j] + b[j];
}

/* The same sums with up to 8 vectors of outputs held in registers through the loop over the
 * inputs: the reference loop reloads and stores y for every input, which here cost as much as
 * reading W. Each output is still b + the products added in input order with one fused
 * multiply-add each, as gcc compiles the reference loop, so the results are bit-identical. */
#if defined(__AVX512F__)
#include <immintrin.h>
enum { LANES = 16 };
typedef __m512 vec_t;
#define VLOAD _mm512_loadu_ps
#define VSTORE _mm512_storeu_ps
#define VSET1 _mm512_set1_ps
#define VFMA _mm512_fmadd_ps
#define VLOAD_Q(q) _mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(_mm_loadu_si128((const __m128i *)(q))))
#elif defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
enum { LANES = 8 };
typedef __m256 vec_t;
#define VLOAD _mm256_loadu_ps
#define VSTORE _mm256_storeu_ps
#define VSET1 _mm256_set1_ps
#define VFMA _mm256_fmadd_ps
#define VLOAD_Q(q) _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(_mm_loadl_epi64((const __m128i *)(q))))
#endif

#ifdef VFMA
static inline __attribute__((always_inline)) void affine_block(
        const float *restrict W, const float *restrict b, const float *restrict x,
        float *restrict y, int n_in, int n_out, int j0, const int k_vec) {
    vec_t acc[8];
    for (int k = 0; k < k_vec; ++k) acc[k] = VLOAD(b + j0 + LANES * k);
    const float *row = W + j0;
    for (int i = 0; i < n_in; ++i, row += n_out) {
        const vec_t xi = VSET1(x[i]);
        for (int k = 0; k < k_vec; ++k) acc[k] = VFMA(xi, VLOAD(row + LANES * k), acc[k]);
    }
    for (int k = 0; k < k_vec; ++k) VSTORE(y + j0 + LANES * k, acc[k]);
}

static inline __attribute__((always_inline)) void affine_q_block(
        const signed char *restrict Q, const float *restrict s, const float *restrict b,
        const float *restrict x, float *restrict y, int n_in, int n_out, int j0,
        const int k_vec) {
    vec_t acc[8];
    for (int k = 0; k < k_vec; ++k) acc[k] = VSET1(0.f);
    const signed char *row = Q + j0;
    for (int i = 0; i < n_in; ++i, row += n_out) {
        const vec_t xi = VSET1(x[i]);
        for (int k = 0; k < k_vec; ++k) acc[k] = VFMA(xi, VLOAD_Q(row + LANES * k), acc[k]);
    }
    for (int k = 0; k < k_vec; ++k)
        VSTORE(y + j0 + LANES * k, VFMA(acc[k], VLOAD(s + j0 + LANES * k),
                                         VLOAD(b + j0 + LANES * k)));
}
#endif

static void affine(const float *restrict W, const float *restrict b, const float *restrict x,
                   float *restrict y, int n_in, int n_out) {
#ifdef VFMA
    if (n_out % LANES == 0) {
        int j = 0;
        for (; n_out - j >= 8 * LANES; j += 8 * LANES) affine_block(W, b, x, y, n_in, n_out, j, 8);
        if (n_out - j >= 4 * LANES) { affine_block(W, b, x, y, n_in, n_out, j, 4); j += 4 * LANES; }
        if (n_out - j >= 2 * LANES) { affine_block(W, b, x, y, n_in, n_out, j, 2); j += 2 * LANES; }
        if (n_out - j >= LANES) affine_block(W, b, x, y, n_in, n_out, j, 1);
        return;
    }
#endif
    affine_any(W, b, x, y, n_in, n_out);
}

static void affine_q(const signed char *restrict Q, const float *restrict s,
                     const float *restrict b, const float *restrict x, float *restrict y,
                     int n_in, int n_out) {
#ifdef VFMA
    if (n_out % LANES == 0) {
        int j = 0;
        for (; n_out - j >= 8 * LANES; j += 8 * LANES)
            affine_q_block(Q, s, b, x, y, n_in, n_out, j, 8);
        if (n_out - j >= 4 * LANES) { affine_q_block(Q, s, b, x, y, n_in, n_out, j, 4); j += 4 * LANES; }
        if (n_out - j >= 2 * LANES) { affine_q_block(Q, s, b, x, y, n_in, n_out, j, 2); j += 2 * LANES; }
        if (n_out - j >= LANES) affine_q_block(Q, s, b, x, y, n_in, n_out, j, 1);
        return;
    }
#endif
    affine_q_any(Q, s, b, x, y, n_in, n_out);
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
    const signed char *q = m->qparams;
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
            if (m->quant[l]) {
                affine_q(q, p, p + b, h, g, a, b);
                q += (long)a * b;
                p += 2L * b;
            } else {
                affine(p, p + (long)a * b, h, g, a, b);
                p += (long)a * b + b;
            }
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
