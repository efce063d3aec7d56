// The scalar math of particle wavelet turbulence (Fujisawa et al. §3.2-3.3, Eq. 4-9), line by
// line as src/turbulence/{wavelet,noise,curl,band,force}.rs write it: the Mexican-hat sums of
// Eq. 6, the quadratic B-spline wavelet noise and its curl, the band sum of Eq. 8 and both
// force models of Eq. 9.
#pragma once

#include "common.cuh"

// ------------------------------------------------------- src/turbulence/wavelet.rs

// The 3D Mexican hat psi(q) = (3 - q^2) exp(-q^2 / 2) at q^2 (`mexican_hat`).
__device__ inline float mexican_hat(float q2) { return (3.0f - q2) * expf(-0.5f * q2); }

// The running sums of Eq. 6: sum_j (u_j - u_i) psi_j and Psi_sum = sum_j |psi_j|
// (`WaveletSum`).
struct WaveletSum {
    float3 weighted = make_float3(0.0f, 0.0f, 0.0f);
    float total = 0.0f;

    // Adds neighbour j at distance r with velocity difference du = u_j - u_i.
    __device__ void add(float3 du, float r, float inv_scale) {
        float q = r * inv_scale;
        float psi = mexican_hat(q * q);
        weighted += du * psi;
        total += fabsf(psi);
    }

    // u_hat_i of Eq. 6; norm = 1 / sqrt(s / h). Zero when nothing was added.
    __device__ float3 transform(float norm) const {
        if (total > 0.0f) {
            return weighted * (norm / total);
        }
        return make_float3(0.0f, 0.0f, 0.0f);
    }

    // e_i = 1/2 |u_hat_i|^2 (Eq. 4).
    __device__ float energy(float norm) const {
        float3 u_hat = transform(norm);
        return 0.5f * dot(u_hat, u_hat);
    }
};

// --------------------------------------------------------- src/turbulence/noise.rs

// The three periodic nodes b, b + 1, b + 2 touching x (tile cells) along one axis of a tile of
// size n, b = floor(x - 1/2), with their quadratic B-spline weights and derivatives at the
// offset t = x - 1/2 - b (`bspline_nodes`, `bspline_weights`).
struct Spline {
    unsigned nodes[3];
    float w[3];
    float dw[3];
};

__device__ inline Spline bspline(float x, int n) {
    float shifted = x - 0.5f;
    float base = floorf(shifted);
    int b = (int)base;
    float t = shifted - base;
    float s = 1.0f - t;
    Spline out;
    for (int k = 0; k < 3; ++k) {
        out.nodes[k] = (unsigned)(((b + k) % n + n) % n);
    }
    out.w[0] = 0.5f * s * s;
    out.w[1] = 0.5f + t * s;
    out.w[2] = 0.5f * t * t;
    out.dw[0] = -s;
    out.dw[1] = s - t;
    out.dw[2] = t;
    return out;
}

// The analytic gradient dN/dp (per tile cell) of the wavelet noise of a tile of size n, x
// fastest (`eval_tile_grad`).
__device__ inline float3 eval_tile_grad(const float* __restrict__ tile, unsigned n, float3 p) {
    Spline sx = bspline(p.x, (int)n);
    Spline sy = bspline(p.y, (int)n);
    Spline sz = bspline(p.z, (int)n);
    float3 grad = make_float3(0.0f, 0.0f, 0.0f);
#pragma unroll
    for (int c = 0; c < 3; ++c) {
#pragma unroll
        for (int b = 0; b < 3; ++b) {
            unsigned row = n * (sy.nodes[b] + n * sz.nodes[c]);
#pragma unroll
            for (int a = 0; a < 3; ++a) {
                float coefficient = tile[row + sx.nodes[a]];
                grad += make_float3(sx.dw[a] * sy.w[b] * sz.w[c], sx.w[a] * sy.dw[b] * sz.w[c],
                                    sx.w[a] * sy.w[b] * sz.dw[c]) *
                        coefficient;
            }
        }
    }
    return grad;
}

// ---------------------------------------------------------- src/turbulence/curl.rs

// w = curl psi of the three decorrelated channels of one tile, offset by CHANNEL_OFFSETS
// tile sizes (`potential_tile`, `curl_tile`).
__device__ inline float3 curl_tile(const float* __restrict__ tile, unsigned n, float3 p) {
    float size = (float)n;
    float3 gx = eval_tile_grad(tile, n, p);
    float3 gy = eval_tile_grad(tile, n, p + make_float3(0.5f, 0.25f, 0.75f) * size);
    float3 gz = eval_tile_grad(tile, n, p + make_float3(0.25f, 0.75f, 0.5f) * size);
    return make_float3(gz.y - gy.z, gx.z - gz.x, gy.x - gx.y);
}

// ---------------------------------------------------------- src/turbulence/band.rs

// 2^(-5/6 (i - i_min)), the amplitude of octave i in Eq. 8 (`band_weight`).
__device__ inline float band_weight(int i, int i_min) {
    return exp2f(-5.0f / 6.0f * (float)(i - i_min));
}

// y(x) = sum_{i = i_min}^{i_max} w(2^i x / base_cell) band_weight(i, i_min) (Eq. 8,
// `turbulence_field_tile`), in every lane of g: lane k sums the octaves i_min + k,
// i_min + k + lanes, ..., and the group adds the lanes' sums.
__device__ inline float3 turbulence_field_tile(const float* __restrict__ tile,
                                               const TurbulenceParams& t, float3 x,
                                               const LaneGroup& g) {
    float3 q = x / t.base_cell;
    float3 y = make_float3(0.0f, 0.0f, 0.0f);
    for (int i = t.i_min + (int)g.lane; i <= t.i_max; i += (int)g.lanes) {
        y += curl_tile(tile, t.tile_size, q * ldexpf(1.0f, i)) * band_weight(i, t.i_min);
    }
    return lane_sum(g, y);
}

// --------------------------------------------------------- src/turbulence/force.rs

// A e_i y(x_i) / dt, the paper's acceleration of Eq. 9 (`acceleration`).
__device__ inline float3 paper_acceleration(float amplitude, float dt, float energy, float3 y) {
    return y * (amplitude * energy / dt);
}

// Bridson et al. 2007's ramp 15/8 r - 10/8 r^3 + 3/8 r^5 of r clamped to [0, 1] (`wall_ramp`).
__device__ inline float wall_ramp(float r) {
    r = fminf(fmaxf(r, 0.0f), 1.0f);
    float r2 = r * r;
    return r * (15.0f - r2 * (10.0f - 3.0f * r2)) / 8.0f;
}

// A |u_hat_i| y(x_i) with |u_hat_i| = sqrt(2 e_i) (`synthesised_velocity`).
__device__ inline float3 synthesised_velocity(float amplitude, float energy, float3 y) {
    return y * (amplitude * sqrtf(2.0f * fmaxf(energy, 0.0f)));
}
