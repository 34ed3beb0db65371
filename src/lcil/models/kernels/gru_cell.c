/* One GRU step's elementwise work, fused: what eager PyTorch does in ~10 kernels each way.

   Built by lcil.models.cell (cc -O3, loaded with ctypes); the same equations as
   lcil.models.cell's torch fallback. Every array is given as a base pointer with a seed
   stride and a row stride (in elements); its last dimension is contiguous. Gate order
   r, z, n as in PyTorch.

   Forward, per seed s and row i (the input share a = gxa (+ gxb), the state's b = h W_hh):
     r = σ(a_r + b_r)   z = σ(a_z + b_z)   g = b_n + b_hn   n = tanh(a_n + r g)
     h' = n + z (h − n)        saved: [r | z | n | q = g r (1 − r)]
   Backward, from dh = ∂/∂h':
     c = dh (1 − z)   ∂pre_n = c (1 − n²)   ∂pre_z = c (h' − n)   ∂pre_r = ∂pre_n q   ∂g = ∂pre_n r
     G = [∂g | ∂pre_r | ∂pre_z | ∂pre_n]      base = dh z (+ d, gradient from elsewhere)

   float32 uses its own exp (Cephes' polynomial, within ~2 ulp of expf) so that the loops
   vectorise: glibc's expf/tanhf are called one element at a time. tanh x = 1 − 2 / (1 + e^2x).
   NaN passes through (the clamps compare, so a NaN is kept), so divergence still shows.
*/
#include <math.h>
#include <stdint.h>
#include <string.h>

static inline float exp_f32(float x) {
    x = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);
    float k = floorf(x * 1.44269504088896341f + 0.5f);
    float f = x - k * 0.693359375f + k * 2.12194440e-4f;
    float p = 1.9875691500e-4f;
    p = p * f + 1.3981999507e-3f;
    p = p * f + 8.3334519073e-3f;
    p = p * f + 4.1665795894e-2f;
    p = p * f + 1.6666665459e-1f;
    p = p * f + 5.0000001201e-1f;
    float y = p * f * f + f + 1.0f;
    int32_t bits = ((int32_t)k + 127) << 23;
    float scale;
    memcpy(&scale, &bits, sizeof scale);
    return y * scale;
}

static inline float sigmoid_f32(float x) { return 1.0f / (1.0f + exp_f32(-x)); }
static inline float tanh_f32(float x) { return 1.0f - 2.0f / (1.0f + exp_f32(2.0f * x)); }
static inline double sigmoid_f64(double x) { return 1.0 / (1.0 + exp(-x)); }
static inline double tanh_f64(double x) { return tanh(x); }

/* Row kernels: each gate's slice is its own restrict pointer, which is what lets gcc vectorise
   (offsets from one pointer by a run-time H defeat its dependence analysis). */
#define DEFINE(T, SUFFIX)                                                                         \
static void forward_row_##SUFFIX(int64_t H, const T *restrict a, const T *restrict a2,          \
                                 const T *restrict b, const T *restrict bn, const T *restrict hp, \
                                 T *restrict ho, T *restrict rz, T *restrict nn, T *restrict qq) { \
    if (a2) {                                                                                    \
        for (int64_t k = 0; k < 2 * H; k++) rz[k] = sigmoid_##SUFFIX((a[k] + a2[k]) + b[k]);    \
    } else {                                                                                     \
        for (int64_t k = 0; k < 2 * H; k++) rz[k] = sigmoid_##SUFFIX(a[k] + b[k]);              \
    }                                                                                            \
    const T *restrict an = a + 2 * H, *restrict bb = b + 2 * H, *restrict zz = rz + H;          \
    const T *restrict an2 = a2 ? a2 + 2 * H : an;                                                \
    T m = a2 ? (T)1 : (T)0;                                                                      \
    for (int64_t k = 0; k < H; k++) {                                                            \
        T r = rz[k], z = zz[k];                                                                  \
        T g = bb[k] + bn[k];                                                                     \
        T n = tanh_##SUFFIX((an[k] + m * an2[k]) + r * g);                                       \
        nn[k] = n;                                                                               \
        qq[k] = g * (r - r * r);                                                                 \
        ho[k] = n + z * (hp[k] - n);                                                             \
    }                                                                                            \
}                                                                                                \
                                                                                                 \
static void backward_row_##SUFFIX(int64_t H, const T *restrict g, const T *restrict e,          \
                                  const T *restrict rr, const T *restrict zz, const T *restrict nn, \
                                  const T *restrict qq, const T *restrict hp, T *restrict o0,    \
                                  T *restrict o1, T *restrict o2, T *restrict o3, T *restrict bo) { \
    for (int64_t k = 0; k < H; k++) {                                                            \
        T r = rr[k], z = zz[k], n = nn[k], q = qq[k];                                            \
        T c = g[k] - g[k] * z;                                                                   \
        T dn = c - c * n * n;                                                                    \
        o0[k] = dn * r;                                                                          \
        o1[k] = dn * q;                                                                          \
        o2[k] = c * (hp[k] - n);                                                                 \
        o3[k] = dn;                                                                              \
        bo[k] = g[k] * z;                                                                        \
    }                                                                                            \
    if (e) {                                                                                     \
        for (int64_t k = 0; k < H; k++) bo[k] += e[k];                                           \
    }                                                                                            \
}                                                                                                \
                                                                                                 \
int gru_forward_##SUFFIX(int64_t S, int64_t N, int64_t H,                                        \
                         const T *gxa, int64_t gxa_s, int64_t gxa_r,                             \
                         const T *gxb, int64_t gxb_s, int64_t gxb_r,                             \
                         const T *gh, int64_t gh_s, int64_t gh_r,                                \
                         const T *bhn, int64_t bhn_s,                                            \
                         const T *h, int64_t h_s, int64_t h_r,                                   \
                         T *h_out, int64_t ho_s, int64_t ho_r,                                   \
                         T *saved, int64_t sv_s, int64_t sv_r) {                                 \
    for (int64_t s = 0; s < S; s++) {                                                            \
        for (int64_t i = 0; i < N; i++) {                                                        \
            T *sv = saved + s * sv_s + i * sv_r;                                                 \
            forward_row_##SUFFIX(H, gxa + s * gxa_s + i * gxa_r,                                 \
                                 gxb ? gxb + s * gxb_s + i * gxb_r : 0, gh + s * gh_s + i * gh_r, \
                                 bhn + s * bhn_s, h + s * h_s + i * h_r, h_out + s * ho_s + i * ho_r, \
                                 sv, sv + 2 * H, sv + 3 * H);                                    \
        }                                                                                        \
    }                                                                                            \
    return 0;                                                                                    \
}                                                                                                \
                                                                                                 \
int gru_backward_##SUFFIX(int64_t S, int64_t N, int64_t H,                                       \
                          const T *dh, int64_t dh_s, int64_t dh_r,                               \
                          const T *d, int64_t d_s, int64_t d_r,                                  \
                          const T *saved, int64_t sv_s, int64_t sv_r,                            \
                          const T *hn, int64_t hn_s, int64_t hn_r,                               \
                          T *G, int64_t G_s, int64_t G_r,                                        \
                          T *base, int64_t b_s, int64_t b_r) {                                   \
    for (int64_t s = 0; s < S; s++) {                                                            \
        for (int64_t i = 0; i < N; i++) {                                                        \
            const T *sv = saved + s * sv_s + i * sv_r;                                           \
            T *out = G + s * G_s + i * G_r;                                                      \
            backward_row_##SUFFIX(H, dh + s * dh_s + i * dh_r, d ? d + s * d_s + i * d_r : 0,    \
                                  sv, sv + H, sv + 2 * H, sv + 3 * H, hn + s * hn_s + i * hn_r,  \
                                  out, out + H, out + 2 * H, out + 3 * H, base + s * b_s + i * b_r); \
        }                                                                                        \
    }                                                                                            \
    return 0;                                                                                    \
}

DEFINE(float, f32)
DEFINE(double, f64)
