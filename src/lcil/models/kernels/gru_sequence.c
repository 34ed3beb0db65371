/* Whole GRU recurrences, forward and backward, one call each: no per-step dispatch at all.

   Built and loaded like gru_cell.c (lcil.models.cell). The encoder is
   lcil.models.gru.GRURecurrence, the decoder FeedbackRecurrence with a TeacherForcing
   feedback (the fed-back output is a constant of the graph); the same equations, the
   products written out row by row (a row's gates are 3H = 96 wide: the inner loops are
   vectorised multiply-adds over them, the weights of a seed stay in cache).

   Layouts (all contiguous, row-major): x (S, L, N, D) time-major; w_x (S, D, 3H);
   w_hh (S, H, 3H); bx (S, 3H) the input share's bias incl. [b_hr, b_hz, 0] (encoder) or
   gf (S, N, 3H) the context share incl. those (decoder); b_hn (S, H); Hs (S, L+1, N, H)
   with Hs[:, 0] = h0; saved (S, L, N, 4H) = [r | z | n | q], q = (h W_hn + b_hn) r (1 − r);
   prefix (L): the rows step t computes. Gradient outputs must be zero on entry; they are
   accumulated. Gate order r, z, n.
*/
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define MAXW 4096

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

/* One vector register of lanes (GCC's vector extension; lane by lane the same IEEE operations
   whatever the target): wider than the hardware's, GCC splits it through memory. A tile of the
   weight gradients is four rows by TILE_COLS registers: 24 of AVX-512's 32, 12 of AVX's 16. */
#if defined(__AVX512F__)
#define VBYTES 64
#define TILE_COLS 6
#elif defined(__AVX__)
#define VBYTES 32
#define TILE_COLS 3
#else
#define VBYTES 16
#define TILE_COLS 3
#endif
typedef float vec_f32 __attribute__((vector_size(VBYTES)));
typedef double vec_f64 __attribute__((vector_size(VBYTES)));
/* Half a register, for the decoder's 8-wide read-out (used from 32-byte registers up). */
typedef float half_f32 __attribute__((vector_size(VBYTES >= 32 ? VBYTES / 2 : VBYTES)));
typedef double half_f64 __attribute__((vector_size(VBYTES >= 32 ? VBYTES / 2 : VBYTES)));

#define HELPERS(T, SFX)                                                                            \
/* out[0:W] += a[0:K] · w (K × W, row-major), a column block of two vector registers at a time,  \
   its sums kept in registers over k (a stack array would be loaded and stored at every k); each   \
   element is still out[j] + a[0] w[0][j] + a[1] w[1][j] + …, in that order. */                   \
static inline __attribute__((always_inline)) void axpy_rows_##SFX(int64_t K, int64_t W, const T *restrict a, const T *restrict w,       \
                            T *restrict out) {                                                   \
    const int64_t VL = (int64_t)(sizeof(vec_##SFX) / sizeof(T));                                 \
    int64_t j = 0;                                                                               \
    /* six independent sums in flight hide the adds' latency (each sum's order is fixed) */      \
    for (; j + 6 * VL <= W; j += 6 * VL) {                                                       \
        vec_##SFX c[6], v;                                                                       \
        for (int b = 0; b < 6; b++) memcpy(&c[b], out + j + b * VL, sizeof v);                   \
        for (int64_t k = 0; k < K; k++) {                                                        \
            for (int b = 0; b < 6; b++) {                                                        \
                memcpy(&v, w + k * W + j + b * VL, sizeof v);                                    \
                c[b] += a[k] * v;                                                                \
            }                                                                                    \
        }                                                                                        \
        for (int b = 0; b < 6; b++) memcpy(out + j + b * VL, &c[b], sizeof v);                   \
    }                                                                                            \
    for (; j + 2 * VL <= W; j += 2 * VL) {                                                       \
        vec_##SFX c0, c1, w0, w1;                                                                \
        memcpy(&c0, out + j, sizeof c0);                                                         \
        memcpy(&c1, out + j + VL, sizeof c1);                                                    \
        for (int64_t k = 0; k < K; k++) {                                                        \
            memcpy(&w0, w + k * W + j, sizeof w0);                                               \
            memcpy(&w1, w + k * W + j + VL, sizeof w1);                                          \
            c0 += a[k] * w0;                                                                     \
            c1 += a[k] * w1;                                                                     \
        }                                                                                        \
        memcpy(out + j, &c0, sizeof c0);                                                         \
        memcpy(out + j + VL, &c1, sizeof c1);                                                    \
    }                                                                                            \
    for (; j + VL <= W; j += VL) {                                                               \
        vec_##SFX c0, w0;                                                                        \
        memcpy(&c0, out + j, sizeof c0);                                                         \
        for (int64_t k = 0; k < K; k++) {                                                        \
            memcpy(&w0, w + k * W + j, sizeof w0);                                               \
            c0 += a[k] * w0;                                                                     \
        }                                                                                        \
        memcpy(out + j, &c0, sizeof c0);                                                         \
    }                                                                                            \
    for (; VBYTES >= 32 && j + VL / 2 <= W; j += VL / 2) { /* e.g. the decoder's read-out */   \
        half_##SFX c0, w0;                                                                       \
        memcpy(&c0, out + j, sizeof c0);                                                         \
        for (int64_t k = 0; k < K; k++) {                                                        \
            memcpy(&w0, w + k * W + j, sizeof w0);                                               \
            c0 += a[k] * w0;                                                                     \
        }                                                                                        \
        memcpy(out + j, &c0, sizeof c0);                                                         \
    }                                                                                            \
    for (; j < W; j++) {                                                                         \
        T c = out[j];                                                                            \
        for (int64_t k = 0; k < K; k++) c += a[k] * w[k * W + j];                                \
        out[j] = c;                                                                              \
    }                                                                                            \
}                                                                                                \
/* out[0:K] += w (K × W) · g[0:W] */                                                             \
static inline __attribute__((always_inline)) void dot_rows_##SFX(int64_t K, int64_t W, const T *restrict g, const T *restrict w,        \
                           T *restrict out) {                                                    \
    for (int64_t k = 0; k < K; k++) {                                                            \
        const T *restrict wk = w + k * W;                                                        \
        T acc = 0;                                                                               \
        for (int64_t j = 0; j < W; j++) acc += wk[j] * g[j];                                     \
        out[k] += acc;                                                                           \
    }                                                                                            \
}                                                                                                \
/* acc (K × W) += a[0:K] ⊗ g[0:W] */                                                             \
static inline __attribute__((always_inline)) void outer_##SFX(int64_t K, int64_t W, const T *restrict a, const T *restrict g,           \
                        T *restrict acc) {                                                       \
    for (int64_t k = 0; k < K; k++) {                                                            \
        T ak = a[k];                                                                             \
        T *restrict row = acc + k * W;                                                           \
        for (int64_t j = 0; j < W; j++) row[j] += ak * g[j];                                     \
    }                                                                                            \
}                                                                                                \
static inline __attribute__((always_inline)) void add_##SFX(int64_t W, const T *restrict g, T *restrict acc) {                         \
    for (int64_t j = 0; j < W; j++) acc[j] += g[j];                                              \
}                                                                                                \
/* gates from pre = input share (3H), gh = h W_hh (3H); writes h', [r|z|n|q] */                  \
static inline __attribute__((always_inline)) void gates_##SFX(int64_t H, const T *restrict pre, const T *restrict gh,                   \
                        const T *restrict bn, const T *restrict hp, T *restrict ho,              \
                        T *restrict rz, T *restrict nn, T *restrict qq) {                        \
    for (int64_t k = 0; k < 2 * H; k++) rz[k] = sigmoid_##SFX(pre[k] + gh[k]);                  \
    const T *restrict zz = rz + H, *restrict pn = pre + 2 * H, *restrict gn = gh + 2 * H;        \
    for (int64_t k = 0; k < H; k++) {                                                            \
        T r = rz[k], z = zz[k];                                                                  \
        T g = gn[k] + bn[k];                                                                     \
        T n = tanh_##SFX(pn[k] + r * g);                                                         \
        nn[k] = n;                                                                               \
        qq[k] = g * (r - r * r);                                                                 \
        ho[k] = n + z * (hp[k] - n);                                                             \
    }                                                                                            \
}                                                                                                \
/* from g = ∂/∂h': gi = [∂pre_r, ∂pre_z, ∂pre_n] (input share), gh = [∂pre_r, ∂pre_z, ∂ghn]      \
   (recurrent share), base = g z */                                                              \
static inline __attribute__((always_inline)) void gate_grads_##SFX(int64_t H, const T *restrict g, const T *restrict sv,                \
                             const T *restrict hn, T *restrict gi, T *restrict gh,               \
                             T *restrict base) {                                                 \
    const T *restrict rr = sv, *restrict zz = sv + H, *restrict nn = sv + 2 * H,                 \
            *restrict qq = sv + 3 * H;                                                           \
    T *restrict gi_z = gi + H, *restrict gi_n = gi + 2 * H;                                      \
    T *restrict gh_z = gh + H, *restrict gh_n = gh + 2 * H;                                      \
    for (int64_t k = 0; k < H; k++) {                                                            \
        T r = rr[k], z = zz[k], n = nn[k], q = qq[k];                                            \
        T c = g[k] - g[k] * z;                                                                   \
        T dn = c - c * n * n;                                                                    \
        T dz = c * (hn[k] - n);                                                                  \
        T dr = dn * q;                                                                           \
        gi[k] = dr; gi_z[k] = dz; gi_n[k] = dn;                                                  \
        gh[k] = dr; gh_z[k] = dz; gh_n[k] = dn * r;                                              \
        base[k] = g[k] * z;                                                                      \
    }                                                                                            \
} \
/* wt (W × K) = w (K × W)ᵀ */                                                                       \
static inline __attribute__((always_inline)) void transpose_##SFX(int64_t K, int64_t W, const T *restrict w, T *restrict wt) {\
    for (int64_t k = 0; k < K; k++)                                                                 \
        for (int64_t j = 0; j < W; j++) wt[j * K + k] = w[k * W + j];                               \
}                                                                                                   \
/* acc (K × W) += A (n × K, row stride lda)ᵀ · B (n × W): a tile of four rows of acc by TILE_COLS\
   vector registers of columns summed in registers over the rows of B (each row of B read once     \
   per tile, 4 TILE_COLS independent sums in flight); every element is still summed over i in order, so     \
   the numbers are those of one element at a time. */                                              \
static inline __attribute__((always_inline)) void gemm_tn_##SFX(int64_t n, int64_t K, int64_t lda, int64_t W, const T *restrict A, const T *restrict B, T *restrict acc) {\
    const int64_t VL = (int64_t)(sizeof(vec_##SFX) / sizeof(T));                                   \
    int64_t k = 0;                                                                                  \
    for (; k + 4 <= K; k += 4) {                                                                    \
        int64_t j = 0;                                                                              \
        for (; j + TILE_COLS * VL <= W; j += TILE_COLS * VL) {                                                      \
            vec_##SFX c[4][TILE_COLS], v;                                                                   \
            for (int r = 0; r < 4; r++)                                                             \
                for (int b = 0; b < TILE_COLS; b++) memcpy(&c[r][b], acc + (k + r) * W + j + b * VL, sizeof v); \
            for (int64_t i = 0; i < n; i++) {                                                       \
                const T *restrict a = A + i * lda + k;                                              \
                const T *restrict bi = B + i * W + j;                                               \
                for (int b = 0; b < TILE_COLS; b++) {                                                       \
                    memcpy(&v, bi + b * VL, sizeof v);                                              \
                    for (int r = 0; r < 4; r++) c[r][b] += a[r] * v;                                \
                }                                                                                   \
            }                                                                                       \
            for (int r = 0; r < 4; r++)                                                             \
                for (int b = 0; b < TILE_COLS; b++) memcpy(acc + (k + r) * W + j + b * VL, &c[r][b], sizeof v); \
        }                                                                                           \
        for (; j < W; j++) {                                                                        \
            T c0 = acc[k * W + j], c1 = acc[(k + 1) * W + j];                                       \
            T c2 = acc[(k + 2) * W + j], c3 = acc[(k + 3) * W + j];                                 \
            for (int64_t i = 0; i < n; i++) {                                                       \
                const T *restrict a = A + i * lda + k;                                              \
                T bj = B[i * W + j];                                                                \
                c0 += a[0] * bj; c1 += a[1] * bj; c2 += a[2] * bj; c3 += a[3] * bj;                 \
            }                                                                                       \
            acc[k * W + j] = c0; acc[(k + 1) * W + j] = c1;                                         \
            acc[(k + 2) * W + j] = c2; acc[(k + 3) * W + j] = c3;                                   \
        }                                                                                           \
    }                                                                                               \
    for (; k < K; k++) {                                                                            \
        T r[W];                                                                                     \
        for (int64_t j = 0; j < W; j++) r[j] = acc[k * W + j];                                      \
        for (int64_t i = 0; i < n; i++) {                                                           \
            T a = A[i * lda + k];                                                                   \
            const T *restrict b = B + i * W;                                                        \
            for (int64_t j = 0; j < W; j++) r[j] += a * b[j];                                       \
        }                                                                                           \
        for (int64_t j = 0; j < W; j++) acc[k * W + j] = r[j];                                      \
    }                                                                                               \
}                                                                                                   \
/* acc[0:W] += Σ rows of B (n × W) */                                                               \
static inline __attribute__((always_inline)) void colsum_##SFX(int64_t n, int64_t W, const T *restrict B, T *restrict acc) {\
    T r[W];                                                                                         \
    for (int64_t j = 0; j < W; j++) r[j] = acc[j];                                                  \
    for (int64_t i = 0; i < n; i++)                                                                 \
        for (int64_t j = 0; j < W; j++) r[j] += B[i * W + j];                                       \
    for (int64_t j = 0; j < W; j++) acc[j] = r[j];                                                  \
}

#define BODY(T, SFX, V, HEXPR)                                                                 \
static int gru_encoder_forward_##V##_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H_in,             \
                              const T *x, const T *w_x, const T *w_hh, const T *bx,              \
                              const T *b_hn, const int64_t *prefix, T *Hs, T *saved) {                                                          \
    const int64_t H = (HEXPR);                                                                              \
    int64_t G3 = 3 * H;                                                                          \
    if (G3 > MAXW) return 1;                                                                     \
    T pre[MAXW], gh[MAXW];                                                                       \
    for (int64_t s = 0; s < S; s++) {                                                            \
        const T *wx = w_x + s * D * G3, *wh = w_hh + s * H * G3, *b = bx + s * G3;               \
        const T *bn = b_hn + s * H;                                                              \
        for (int64_t t = 0; t < L; t++) {                                                        \
            for (int64_t i = 0; i < prefix[t]; i++) {                                            \
                const T *xi = x + ((s * L + t) * N + i) * D;                                     \
                const T *hp = Hs + ((s * (L + 1) + t) * N + i) * H;                              \
                T *ho = Hs + ((s * (L + 1) + t + 1) * N + i) * H;                                \
                T *sv = saved + ((s * L + t) * N + i) * 4 * H;                                   \
                memcpy(pre, b, G3 * sizeof(T));                                                  \
                memset(gh, 0, G3 * sizeof(T));                                                   \
                axpy_rows_##SFX(D, G3, xi, wx, pre);                                             \
                axpy_rows_##SFX(H, G3, hp, wh, gh);                                              \
                gates_##SFX(H, pre, gh, bn, hp, ho, sv, sv + 2 * H, sv + 3 * H);                 \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    return 0;                                                                                    \
}                                                                                                \
                                                                                                 \
/* d_outs (S, L, N, H) or NULL; d_last (S, N, H) or NULL, entering at step lengths[s, i] − 1     \
   (lengths NULL: the last step). Outputs: dh (S, N, H) → ∂h0; d_w_x, d_w_hh, d_bx (S, 3H)      \
   the input share's bias, d_bh (S, 3H) = [Σ∂pre_r, Σ∂pre_z, Σ∂ghn]; dx (S, L, N, D) or NULL. */ \
static int gru_encoder_backward_##V##_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H_in,\
                               const T *x, const T *w_x, const T *w_hh, const T *Hs,                \
                               const T *saved, const int64_t *prefix, const T *d_outs,              \
                               const T *d_last, const int64_t *lengths, T *dh, T *d_w_x,            \
                               T *d_w_hh, T *d_bx, T *d_bh, T *dx) {                                \
    const int64_t H = (HEXPR);                                                                      \
    int64_t G3 = 3 * H;                                                                             \
    if (G3 > MAXW || D > MAXW) return 1;                                                            \
    T g[MAXW];                                                                                      \
    T *GI = malloc(sizeof(T) * (2 * N * G3 + G3 * (H + D)));                                        \
    if (!GI) return 2;                                                                              \
    T *GH = GI + N * G3, *whT = GH + N * G3, *wxT = whT + G3 * H;                                   \
    for (int64_t s = 0; s < S; s++) {                                                               \
        transpose_##SFX(H, G3, w_hh + s * H * G3, whT);                                             \
        transpose_##SFX(D, G3, w_x + s * D * G3, wxT);                                              \
        T *dwx = d_w_x + s * D * G3, *dwh = d_w_hh + s * H * G3;                                    \
        T *dbx = d_bx + s * G3, *dbh = d_bh + s * G3;                                               \
        for (int64_t t = L - 1; t >= 0; t--) {                                                      \
            int64_t n = prefix[t];                                                                  \
            const T *xt = x + (s * L + t) * N * D;                                                  \
            const T *hpt = Hs + (s * (L + 1) + t) * N * H, *hnt = hpt + N * H;                      \
            for (int64_t i = 0; i < n; i++) {                                                       \
                T *dhi = dh + (s * N + i) * H;                                                      \
                memcpy(g, dhi, H * sizeof(T));                                                      \
                if (d_outs) add_##SFX(H, d_outs + ((s * L + t) * N + i) * H, g);                    \
                if (d_last && (lengths ? lengths[s * N + i] - 1 == t : t == L - 1))                 \
                    add_##SFX(H, d_last + (s * N + i) * H, g);                                      \
                gate_grads_##SFX(H, g, saved + ((s * L + t) * N + i) * 4 * H, hnt + i * H, GI + i * G3, GH + i * G3, dhi);\
                if (dx) axpy_rows_##SFX(G3, D, GI + i * G3, wxT, dx + ((s * L + t) * N + i) * D);   \
                axpy_rows_##SFX(G3, H, GH + i * G3, whT, dhi);                                      \
            }                                                                                       \
            colsum_##SFX(n, G3, GI, dbx);                                                           \
            colsum_##SFX(n, G3, GH, dbh);                                                           \
            gemm_tn_##SFX(n, D, D, G3, xt, GI, dwx);                                                \
            gemm_tn_##SFX(n, H, H, G3, hpt, GH, dwh);                                               \
        }                                                                                           \
    }                                                                                               \
    free(GI);                                                                                       \
    return 0;                                                                                       \
}                                                                                                   \
                                                                                                    \
/* Teacher-forced decoder. x_0 = 0; x_t = target[t − 1] where teach[s, t] > 0.5, else the own    \
   previous output out_{t−1} (teach NULL: always). out_t = h_{t+1} w_out + b_out. Writes Hs,     \
   saved, X (S, L, N, D) the inputs read, outs (S, L, N, O) (zero on entry; rows a step skips    \
   stay zero). */                                                                                \
static int gru_decoder_forward_##V##_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H_in, int64_t O,  \
                              const T *gf, const T *w_x, const T *w_hh, const T *b_hn,           \
                              const T *w_out, const T *b_out, const T *target, const T *teach,   \
                              int64_t teach_s, const int64_t *prefix, T *Hs, T *saved, T *X,     \
                              T *outs) {                                                          \
    const int64_t H = (HEXPR);                                                                                                                            \
    int64_t G3 = 3 * H;                                                                          \
    if (G3 > MAXW || O > MAXW) return 1;                                                         \
    T pre[MAXW], gh[MAXW];                                                                       \
    for (int64_t s = 0; s < S; s++) {                                                            \
        const T *wx = w_x + s * D * G3, *wh = w_hh + s * H * G3, *bn = b_hn + s * H;             \
        const T *wo = w_out + s * H * O, *bo = b_out + s * O;                                    \
        for (int64_t t = 0; t < L; t++) {                                                        \
            int own = teach ? !(teach[s * teach_s + t] > (T)0.5) : 1;                            \
            for (int64_t i = 0; i < prefix[t]; i++) {                                            \
                T *xi = X + ((s * L + t) * N + i) * D;                                           \
                if (t == 0) memset(xi, 0, D * sizeof(T));                                        \
                else if (own) memcpy(xi, outs + ((s * L + t - 1) * N + i) * O, D * sizeof(T));  \
                else memcpy(xi, target + ((s * L + t - 1) * N + i) * D, D * sizeof(T));         \
                const T *hp = Hs + ((s * (L + 1) + t) * N + i) * H;                              \
                T *ho = Hs + ((s * (L + 1) + t + 1) * N + i) * H;                                \
                T *sv = saved + ((s * L + t) * N + i) * 4 * H;                                   \
                memcpy(pre, gf + (s * N + i) * G3, G3 * sizeof(T));                              \
                memset(gh, 0, G3 * sizeof(T));                                                   \
                axpy_rows_##SFX(D, G3, xi, wx, pre);                                             \
                axpy_rows_##SFX(H, G3, hp, wh, gh);                                              \
                gates_##SFX(H, pre, gh, bn, hp, ho, sv, sv + 2 * H, sv + 3 * H);                 \
                T *oi = outs + ((s * L + t) * N + i) * O;                                        \
                memcpy(oi, bo, O * sizeof(T));                                                   \
                axpy_rows_##SFX(H, O, ho, wo, oi);                                               \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    return 0;                                                                                    \
}                                                                                                \
                                                                                                 \
/* d_out (S, L, N, O). Outputs: dh → ∂h0; d_gf (S, N, 3H) each row's input-share gradient       \
   summed over steps; d_w_x, d_w_hh, d_bh (S, 3H) = [Σ∂pre_r, Σ∂pre_z, Σ∂ghn], d_w_out,         \
   d_b_out (S, O). */                                                                            \
static int gru_decoder_backward_##V##_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H_in, int64_t O,\
                               const T *X, const T *w_x, const T *w_hh, const T *w_out,             \
                               const T *Hs, const T *saved, const int64_t *prefix,                  \
                               const T *d_out, T *dh, T *d_gf, T *d_w_x, T *d_w_hh, T *d_bh,        \
                               T *d_w_out, T *d_b_out) {                                            \
    const int64_t H = (HEXPR);                                                                      \
    int64_t G3 = 3 * H;                                                                             \
    if (G3 > MAXW) return 1;                                                                        \
    T g[MAXW];                                                                                      \
    T *GI = malloc(sizeof(T) * (2 * N * G3 + G3 * H + O * H));                                      \
    if (!GI) return 2;                                                                              \
    T *GH = GI + N * G3, *whT = GH + N * G3, *woT = whT + G3 * H;                                   \
    for (int64_t s = 0; s < S; s++) {                                                               \
        transpose_##SFX(H, G3, w_hh + s * H * G3, whT);                                             \
        transpose_##SFX(H, O, w_out + s * H * O, woT);                                              \
        T *dwx = d_w_x + s * D * G3, *dwh = d_w_hh + s * H * G3, *dbh = d_bh + s * G3;              \
        T *dwo = d_w_out + s * H * O, *dbo = d_b_out + s * O;                                       \
        for (int64_t t = L - 1; t >= 0; t--) {                                                      \
            int64_t n = prefix[t];                                                                  \
            const T *xt = X + (s * L + t) * N * D, *dot = d_out + (s * L + t) * N * O;              \
            const T *hpt = Hs + (s * (L + 1) + t) * N * H, *hnt = hpt + N * H;                      \
            for (int64_t i = 0; i < n; i++) {                                                       \
                T *dhi = dh + (s * N + i) * H;                                                      \
                memcpy(g, dhi, H * sizeof(T));                                                      \
                axpy_rows_##SFX(O, H, dot + i * O, woT, g);                                         \
                gate_grads_##SFX(H, g, saved + ((s * L + t) * N + i) * 4 * H, hnt + i * H, GI + i * G3, GH + i * G3, dhi);\
                add_##SFX(G3, GI + i * G3, d_gf + (s * N + i) * G3);                                \
                axpy_rows_##SFX(G3, H, GH + i * G3, whT, dhi);                                      \
            }                                                                                       \
            colsum_##SFX(n, O, dot, dbo);                                                           \
            colsum_##SFX(n, G3, GH, dbh);                                                           \
            gemm_tn_##SFX(n, H, H, O, hnt, dot, dwo);                                               \
            gemm_tn_##SFX(n, D, D, G3, xt, GI, dwx);                                                \
            gemm_tn_##SFX(n, H, H, G3, hpt, GH, dwh);                                               \
        }                                                                                           \
    }                                                                                               \
    free(GI);                                                                                       \
    return 0;                                                                                       \
}

#define WRAPPERS(T, SFX)                                                                      \
int gru_encoder_forward_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H,             \
                              const T *x, const T *w_x, const T *w_hh, const T *bx,              \
                              const T *b_hn, const int64_t *prefix, T *Hs, T *saved) {                       \
    if (H == 32) return gru_encoder_forward_h32_##SFX(S, L, N, D, H, x, w_x, w_hh, bx, b_hn, prefix, Hs, saved);    \
    return gru_encoder_forward_any_##SFX(S, L, N, D, H, x, w_x, w_hh, bx, b_hn, prefix, Hs, saved);                 \
}                                                                                              \
int gru_encoder_backward_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H,            \
                               const T *x, const T *w_x, const T *w_hh, const T *Hs,             \
                               const T *saved, const int64_t *prefix, const T *d_outs,           \
                               const T *d_last, const int64_t *lengths, T *dh, T *d_w_x,         \
                               T *d_w_hh, T *d_bx, T *d_bh, T *dx) {                       \
    if (H == 32) return gru_encoder_backward_h32_##SFX(S, L, N, D, H, x, w_x, w_hh, Hs, saved, prefix, d_outs, d_last, lengths, dh, d_w_x, d_w_hh, d_bx, d_bh, dx);    \
    return gru_encoder_backward_any_##SFX(S, L, N, D, H, x, w_x, w_hh, Hs, saved, prefix, d_outs, d_last, lengths, dh, d_w_x, d_w_hh, d_bx, d_bh, dx);                 \
}                                                                                              \
int gru_decoder_forward_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H, int64_t O,  \
                              const T *gf, const T *w_x, const T *w_hh, const T *b_hn,           \
                              const T *w_out, const T *b_out, const T *target, const T *teach,   \
                              int64_t teach_s, const int64_t *prefix, T *Hs, T *saved, T *X,     \
                              T *outs) {                       \
    if (H == 32) return gru_decoder_forward_h32_##SFX(S, L, N, D, H, O, gf, w_x, w_hh, b_hn, w_out, b_out, target, teach, teach_s, prefix, Hs, saved, X, outs);    \
    return gru_decoder_forward_any_##SFX(S, L, N, D, H, O, gf, w_x, w_hh, b_hn, w_out, b_out, target, teach, teach_s, prefix, Hs, saved, X, outs);                 \
}                                                                                              \
int gru_decoder_backward_##SFX(int64_t S, int64_t L, int64_t N, int64_t D, int64_t H, int64_t O, \
                               const T *X, const T *w_x, const T *w_hh, const T *w_out,          \
                               const T *Hs, const T *saved, const int64_t *prefix,               \
                               const T *d_out, T *dh, T *d_gf, T *d_w_x, T *d_w_hh, T *d_bh,     \
                               T *d_w_out, T *d_b_out) {                       \
    if (H == 32) return gru_decoder_backward_h32_##SFX(S, L, N, D, H, O, X, w_x, w_hh, w_out, Hs, saved, prefix, d_out, dh, d_gf, d_w_x, d_w_hh, d_bh, d_w_out, d_b_out);    \
    return gru_decoder_backward_any_##SFX(S, L, N, D, H, O, X, w_x, w_hh, w_out, Hs, saved, prefix, d_out, dh, d_gf, d_w_x, d_w_hh, d_bh, d_w_out, d_b_out);                 \
}

HELPERS(float, f32)
HELPERS(double, f64)
/* H = 32 (Table 6.1) compiled with the sizes known: the gate rows (96) stay in registers. */
BODY(float, f32, h32, 32)
BODY(double, f64, h32, 32)
BODY(float, f32, any, H_in)
BODY(double, f64, any, H_in)
WRAPPERS(float, f32)
WRAPPERS(double, f64)
