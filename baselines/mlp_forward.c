/* The forward pass of a trained imitation policy (an MLP or an ensemble of same-shaped MLPs)
 * for ONE observation, compiled once per machine by baselines.inference and called through
 * ctypes. Numpy spends most of a single-observation forward pass in per-operation overhead
 * (about 2-3 us per operation here); this does the whole pass in one call.
 *
 * Layout (written by baselines.inference.CompiledForward), per member, per layer l:
 *   a float32 layer: W_l as [n_in][n_out] (row i = the weights of input i), then b_l;
 *   an integer layer (quant[l] != 0): in the float parameters inv_l (the input's quantisation:
 *   x_q = round(x * inv_l), |x_q| <= 32767), the output scales s_l [n_out], then b_l; in the
 *   int8 parameters Q_l as [ceil(n_in / 2)][n_out][2] (inputs 2k and 2k + 1 of output j side
 *   by side, a zero row padding an odd n_in). The layer is y = s_l * (x_q @ Q_l) + b_l with the
 *   sums in exact int32 arithmetic, so every path (AVX-512 VNNI, the plain loop, numpy) gives
 *   the same sums; its weights are a quarter of the float bytes (reading them bounds the pass)
 *   and one instruction multiplies and adds 32 of them.
 * The input is standardised (x * scale - shift), clipped to +-clip when clip > 0; the hidden
 * layers apply the activation; the members' outputs are averaged, then clipped to [-1, 1].
 * The float matrix-vector products add the inputs' rows in input order (no -ffast-math: the sums
 * keep their order, results are reproducible), vectorised over the outputs.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { ACT_TANH = 0, ACT_RELU = 1, ACT_ELU = 2 };

typedef struct {
    int n_members, n_layers, act, max_width;
    int *sizes;          /* n_layers + 1 widths: input, hidden..., output */
    int *quant;          /* per layer: 1 for an integer layer */
    float *params;       /* all members' float weights, scales and biases */
    signed char *qparams;/* all members' integer weights */
    float *scale, *shift, clip;
    float *x0, *h0, *h1, *acc;
    float *hid;          /* every member's last hidden layer [n_members][max_width] */
    float *out;          /* every member's output [n_members][n_out] */
    float *spare;        /* an output nobody reads */
    /* layer l's parameters within a member: float_off[l].., byte_off[l]..; [n_layers]: a
     * member's size (members follow each other) */
    long long *float_off, *byte_off;
    short *xq;           /* an integer layer's quantised input (an odd width padded by 0) */
    int *iacc;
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

void morph_mlp_free(void *handle);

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
    m->float_off = malloc(sizeof(long long) * (n_layers + 1));
    m->byte_off = malloc(sizeof(long long) * (n_layers + 1));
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
    m->x0 = malloc(sizeof(float) * w);
    m->xq = malloc(sizeof(short) * 2 * (w + 2));   /* the input's, then a hidden layer's */
    m->iacc = malloc(sizeof(int) * w);
    m->hid = malloc(sizeof(float) * w * n_members);
    m->out = malloc(sizeof(float) * sizes[n_layers] * n_members);
    m->spare = malloc(sizeof(float) * (sizes[n_layers] > 16 ? sizes[n_layers] : 16));
    m->h0 = malloc(sizeof(float) * w);
    m->h1 = malloc(sizeof(float) * w);
    m->acc = malloc(sizeof(float) * sizes[n_layers]);
    if (!m->sizes || !m->quant || !m->float_off || !m->byte_off || !m->params || !m->qparams || !m->scale || !m->shift || !m->x0
            || !m->xq || !m->iacc || !m->hid || !m->out || !m->spare || !m->h0 || !m->h1
            || !m->acc) {
        morph_mlp_free(m);
        return NULL;
    }
    m->float_off[0] = m->byte_off[0] = 0;
    for (int l = 0; l < n_layers; ++l) {
        const long long a = sizes[l], b = sizes[l + 1];
        m->quant[l] = quant[l];
        m->float_off[l + 1] = m->float_off[l] + (quant[l] ? 1 + 2 * b : a * b + b);
        m->byte_off[l + 1] = m->byte_off[l] + (quant[l] ? 2 * ((a + 1) / 2) * b : 0);
    }
    memcpy(m->params, params, sizeof(float) * n_params);
    if (n_qparams > 0) memcpy(m->qparams, qparams, n_qparams);
    memcpy(m->scale, scale, sizeof(float) * sizes[0]);
    memcpy(m->shift, shift, sizeof(float) * sizes[0]);
    return m;
}

void morph_mlp_free(void *handle) {
    mlp_t *m = handle;
    if (!m) return;
    free(m->sizes); free(m->quant); free(m->float_off); free(m->byte_off); free(m->params); free(m->qparams); free(m->scale);
    free(m->shift); free(m->x0); free(m->xq); free(m->iacc); free(m->hid); free(m->out);
    free(m->spare);
    free(m->h0); free(m->h1); free(m->acc); free(m);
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

/* The integer layer (header): x quantised into xq, y = s * (xq @ Q) + b; the plain loop. */
static void quantise(const float *restrict x, float inv, short *restrict xq, int n_in) {
    /* to nearest, ties to even, as numpy's rint: adding and subtracting 1.5 * 2^23 rounds any
     * |v| < 2^22 so under the default rounding mode, and the loop stays vectorisable */
    const float magic = 12582912.f;
    for (int i = 0; i < n_in; ++i) {
        float v = x[i] * inv;
        v = v < -32767.f ? -32767.f : (v > 32767.f ? 32767.f : v);
        xq[i] = (short)(int)((v + magic) - magic);
    }
    xq[n_in] = 0;
}

static void affine_int_any(const signed char *restrict Q, const float *restrict s,
                           const float *restrict b, const short *restrict xq,
                           int *restrict acc, float *restrict y, int n_in, int n_out) {
    for (int j = 0; j < n_out; ++j) acc[j] = 0;
    for (int k = 0; k < (n_in + 1) / 2; ++k) {
        const int x0 = xq[2 * k], x1 = xq[2 * k + 1];
        const signed char *restrict row = Q + 2L * k * n_out;
        for (int j = 0; j < n_out; ++j) acc[j] += x0 * row[2 * j] + x1 * row[2 * j + 1];
    }
    for (int j = 0; j < n_out; ++j) y[j] = (float)acc[j] * s[j] + b[j];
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
#elif defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
enum { LANES = 8 };
typedef __m256 vec_t;
#define VLOAD _mm256_loadu_ps
#define VSTORE _mm256_storeu_ps
#define VSET1 _mm256_set1_ps
#define VFMA _mm256_fmadd_ps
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

#endif

#if defined(__AVX512F__) && defined(__AVX512VNNI__)
/* 8 vectors of 16 int32 sums at most; one vpdpwssd adds 2 inputs' products to 16 outputs. */
static inline __attribute__((always_inline)) void affine_int_block(
        const signed char *restrict Q, const float *restrict s, const float *restrict b,
        const short *restrict xq, float *restrict y, int n_in, int n_out, int j0,
        const int k_vec) {
    __m512i acc[8];
    for (int k = 0; k < k_vec; ++k) acc[k] = _mm512_setzero_si512();
    const signed char *row = Q + 2L * j0;
    for (int i = 0; i < (n_in + 1) / 2; ++i, row += 2L * n_out) {
        int pair;
        memcpy(&pair, xq + 2 * i, sizeof(pair));
        const __m512i xi = _mm512_set1_epi32(pair);
        for (int k = 0; k < k_vec; ++k)
            acc[k] = _mm512_dpwssd_epi32(acc[k], xi, _mm512_cvtepi8_epi16(
                _mm256_loadu_si256((const __m256i *)(row + 32 * k))));
    }
    for (int k = 0; k < k_vec; ++k)
        _mm512_storeu_ps(y + j0 + 16 * k,
                         _mm512_fmadd_ps(_mm512_cvtepi32_ps(acc[k]), _mm512_loadu_ps(s + j0 + 16 * k),
                                         _mm512_loadu_ps(b + j0 + 16 * k)));
}
#endif

static void affine_int(const signed char *restrict Q, const float *restrict s, const float *restrict b,
                       const short *restrict xq, int *restrict iacc, float *restrict y,
                       int n_in, int n_out) {
#if defined(__AVX512F__) && defined(__AVX512VNNI__)
    if (n_out % 16 == 0) {
        int j = 0;
        for (; n_out - j >= 128; j += 128) affine_int_block(Q, s, b, xq, y, n_in, n_out, j, 8);
        if (n_out - j >= 64) { affine_int_block(Q, s, b, xq, y, n_in, n_out, j, 4); j += 64; }
        if (n_out - j >= 32) { affine_int_block(Q, s, b, xq, y, n_in, n_out, j, 2); j += 32; }
        if (n_out - j >= 16) affine_int_block(Q, s, b, xq, y, n_in, n_out, j, 1);
        return;
    }
#endif
    affine_int_any(Q, s, b, xq, iacc, y, n_in, n_out);
}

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

static void activate(float *restrict h, int n, int act) {
    if (act == ACT_RELU) {
        for (int j = 0; j < n; ++j) h[j] = h[j] > 0.f ? h[j] : 0.f;
    } else if (act == ACT_TANH) {
        for (int j = 0; j < n; ++j) h[j] = fast_tanh(h[j]);
    } else {
        for (int j = 0; j < n; ++j) h[j] = h[j] > 0.f ? h[j] : expm1f(h[j]);
    }
}

/* One layer l of one member: its parameters at p (float) and q (integer), input h, output g. */
static void layer(mlp_t *m, int l, const float *p, const signed char *q, const float *h,
                  float *g, float *inv0) {
    const int a = m->sizes[l], b = m->sizes[l + 1];
    if (m->quant[l]) {
        const float inv = p[0];
        short *xq = m->xq + (l == 0 ? 0 : m->max_width + 2);
        if (l > 0 || inv != *inv0) quantise(h, inv, xq, a);
        if (l == 0) *inv0 = inv;              /* the next members reuse the quantised input */
        affine_int(q, p + 1, p + 1 + b, xq, m->iacc, g, a, b);
    } else {
        affine(p, p + (long)a * b, h, g, a, b);
    }
}

#if defined(__AVX512F__)
/* A narrow float output layer of 8 members at once, member k's weights at Ws[k]: each
 * output still adds its inputs in order (bit-identical to affine), but the members' chains of
 * fused multiply-adds are independent, so they overlap instead of waiting on each other. */
static void narrow_members(const float *const *Ws, const float *const *hs, float *const *ys,
                           int n_in, int n_out) {
    const __mmask16 mask = (__mmask16)((1u << n_out) - 1u);
    __m512 acc[8];
    for (int k = 0; k < 8; ++k) acc[k] = _mm512_maskz_loadu_ps(mask, Ws[k] + (long)n_in * n_out);
    for (int i = 0; i < n_in; ++i)
        for (int k = 0; k < 8; ++k)
            acc[k] = _mm512_fmadd_ps(_mm512_set1_ps(hs[k][i]),
                                     _mm512_maskz_loadu_ps(mask, Ws[k] + (long)i * n_out), acc[k]);
    for (int k = 0; k < 8; ++k) _mm512_mask_storeu_ps(ys[k], mask, acc[k]);
}
#endif

/* out[n_out] = the policy's action for one observation x[n_in]; returns 1 (out untouched) if x
 * holds a NaN or an infinity, 0 otherwise. */
int morph_mlp_forward(void *handle, const float *x, float *out) {
    mlp_t *m = handle;
    const int n_in = m->sizes[0], L = m->n_layers, n_out = m->sizes[L], w = m->max_width;
    for (int i = 0; i < n_in; ++i)
        if (!isfinite(x[i])) return 1;
    for (int i = 0; i < n_in; ++i) {                    /* the members share the input */
        float z = x[i] * m->scale[i] - m->shift[i];
        if (m->clip > 0.f) z = z < -m->clip ? -m->clip : (z > m->clip ? m->clip : z);
        m->x0[i] = z;
    }
    float inv0 = 0.f;                    /* the scale of the quantised input (0: none yet) */
    const long long member_floats = m->float_off[L], member_bytes = m->byte_off[L];
    const long long out_float = m->float_off[L - 1], out_byte = m->byte_off[L - 1];
    /* every member's hidden layers, the last one kept per member */
    for (int k = 0; k < m->n_members; ++k) {
        const float *p = m->params + k * member_floats;
        const signed char *q = m->qparams + k * member_bytes;
        const float *h = m->x0;
        for (int l = 0; l < L - 1; ++l) {
            float *g = l == L - 2 ? m->hid + (long)k * w : (l % 2 == 0 ? m->h0 : m->h1);
            layer(m, l, p + m->float_off[l], q + m->byte_off[l], h, g, &inv0);
            activate(g, m->sizes[l + 1], m->act);
            h = g;
        }
    }
    /* the output layer of every member */
    int k = 0;
#if defined(__AVX512F__)
    if (!m->quant[L - 1] && n_out < 16) {
        const int a = m->sizes[L - 1];
        for (; k < m->n_members; k += 8) {
            const float *Ws[8], *hs[8];
            float *ys[8];
            for (int r = 0; r < 8; ++r) {       /* short of 8: the last member again, unused */
                const int kr = k + r < m->n_members ? k + r : m->n_members - 1;
                Ws[r] = m->params + kr * member_floats + out_float;
                hs[r] = L == 1 ? m->x0 : m->hid + (long)kr * w;
                ys[r] = k + r < m->n_members ? m->out + (long)kr * n_out : m->spare;
            }
            narrow_members(Ws, hs, ys, a, n_out);
        }
    }
#endif
    for (; k < m->n_members; ++k)
        layer(m, L - 1, m->params + k * member_floats + out_float,
              m->qparams + k * member_bytes + out_byte,
              L == 1 ? m->x0 : m->hid + (long)k * w, m->out + (long)k * n_out, &inv0);
    for (int j = 0; j < n_out; ++j) {
        float v = 0.f;
        for (int r = 0; r < m->n_members; ++r) v += m->out[(long)r * n_out + j];
        v /= (float)m->n_members;
        out[j] = v < -1.f ? -1.f : (v > 1.f ? 1.f : v);
    }
    return 0;
}
