/* kern_i8_avx2.h -- the int8 GEMV (kern.h) in AVX2, 16 bytes of a row at a
 * time widened to 16 bits (offset removed) and multiplied by vpmaddwd into
 * 8 int32 lanes: exact, as the integer sums every variant makes.  Included
 * by kern_avx2.c (its table) and kern_avx512.c (the AVX-512 table on a CPU
 * without AVX512_VNNI), each compiled with AVX2. */
#ifndef RG_KERN_I8_AVX2_H
#define RG_KERN_I8_AVX2_H

#include "kern.h"

#include <immintrin.h>

/* 16 weights as signed 16-bit values q = byte - 128 */
static inline __m256i ai8_w16(const rg_q8 *w)
{
    __m256i u = _mm256_cvtepu8_epi16(_mm_loadu_si128((const __m128i *)w));
    return _mm256_sub_epi16(u, _mm256_set1_epi16(128));
}

static inline int32_t ai8_hsum(__m256i v)
{
    __m128i s = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4e));
    s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0xb1));
    return _mm_cvtsi128_si32(s);
}

/* Four rows at a time, x's 16-bit copy loaded once for all four; the k tail
 * and the last rows one value at a time. */
static inline void ai8_gemv(int N, int K, const rg_q8 *W, int ldw, const float *s,
                            const float *x, float *y)
{
    int8_t xq[RG_I8_CHUNK];
    int16_t xw[RG_I8_CHUNK];
    for (int k0 = 0; k0 < K; k0 += RG_I8_CHUNK) {
        int kn = K - k0 < RG_I8_CHUNK ? K - k0 : RG_I8_CHUNK, kv = kn & ~15;
        int32_t sum;
        float sx = rg_i8_quantize_chunk(x + k0, kn, xq, &sum);
        for (int k = 0; k < kn; k++)
            xw[k] = xq[k];
        int n = 0;
        for (; n + 4 <= N; n += 4) {
            const rg_q8 *w0 = W + (size_t)n * ldw + k0, *w1 = w0 + ldw, *w2 = w1 + ldw,
                        *w3 = w2 + ldw;
            __m256i a0 = _mm256_setzero_si256(), a1 = a0, a2 = a0, a3 = a0;
            for (int k = 0; k < kv; k += 16) {
                __m256i xv = _mm256_loadu_si256((const __m256i *)(xw + k));
                a0 = _mm256_add_epi32(a0, _mm256_madd_epi16(ai8_w16(w0 + k), xv));
                a1 = _mm256_add_epi32(a1, _mm256_madd_epi16(ai8_w16(w1 + k), xv));
                a2 = _mm256_add_epi32(a2, _mm256_madd_epi16(ai8_w16(w2 + k), xv));
                a3 = _mm256_add_epi32(a3, _mm256_madd_epi16(ai8_w16(w3 + k), xv));
            }
            y[n] = rg_i8_apply(y[n], s[n], sx, rg_i8_dot_tail(ai8_hsum(a0), w0, xq, kv, kn));
            y[n + 1] = rg_i8_apply(y[n + 1], s[n + 1], sx,
                                   rg_i8_dot_tail(ai8_hsum(a1), w1, xq, kv, kn));
            y[n + 2] = rg_i8_apply(y[n + 2], s[n + 2], sx,
                                   rg_i8_dot_tail(ai8_hsum(a2), w2, xq, kv, kn));
            y[n + 3] = rg_i8_apply(y[n + 3], s[n + 3], sx,
                                   rg_i8_dot_tail(ai8_hsum(a3), w3, xq, kv, kn));
        }
        for (; n < N; n++) {
            const rg_q8 *w0 = W + (size_t)n * ldw + k0;
            __m256i a0 = _mm256_setzero_si256();
            for (int k = 0; k < kv; k += 16)
                a0 = _mm256_add_epi32(
                    a0, _mm256_madd_epi16(ai8_w16(w0 + k),
                                          _mm256_loadu_si256((const __m256i *)(xw + k))));
            y[n] = rg_i8_apply(y[n], s[n], sx, rg_i8_dot_tail(ai8_hsum(a0), w0, xq, kv, kn));
        }
    }
}

#endif
