/* The counter-based draws of protocol/draws.py, for C kernels (header only).
 *
 * Bit for bit the same as the Python definitions: every operation is on uint64_t, so it
 * wraps mod 2**64 as the hash wants, and uniform() is exact ((k >> 11) < 2**53 converts
 * to double without rounding, and the product by 2**-53 only changes the exponent).
 * The stream numbers are those of protocol.draws.Stream (checked by the tests).
 */
#ifndef IGRL_DRAWS_H
#define IGRL_DRAWS_H

#include <stdint.h>

#define IGRL_GOLDEN UINT64_C(0x9E3779B97F4A7C15)

enum igrl_stream {
    IGRL_WORLD = 0,        /* counters: world index in the run */
    IGRL_ACTION = 1,       /* counters: agent id, tick */
    IGRL_MOVE_ORDER = 2,   /* counters: tick, agent id */
    IGRL_FUSION_ORDER = 3, /* counters: tick, id of the candidate's west/north agent */
    IGRL_RESPAWN = 4,      /* counters: tick, cube id */
    IGRL_PLACE_CUBE = 5,   /* counters: tick, cube id */
    IGRL_PLACE_AGENT = 6,  /* counters: tick, agent id */
    IGRL_DERIVED = 7,      /* counters: what for (run seeds of an experiment's phases) */
    IGRL_N_STREAMS = 8
};

/* The SplitMix64 finaliser. */
static inline uint64_t igrl_mix(uint64_t x)
{
    x ^= x >> 30;
    x *= UINT64_C(0xBF58476D1CE4E5B9);
    x ^= x >> 27;
    x *= UINT64_C(0x94D049BB133111EB);
    return x ^ (x >> 31);
}

/* key(seed): the prefix of every key of that seed. */
static inline uint64_t igrl_key(uint64_t seed)
{
    return igrl_mix(seed + IGRL_GOLDEN);
}

/* key(seed, *cs, counter) from h = key(seed, *cs). */
static inline uint64_t igrl_extend(uint64_t h, uint64_t counter)
{
    return igrl_mix(h + counter * IGRL_GOLDEN + IGRL_GOLDEN);
}

/* A key -> a double in [0, 1) with 53 random bits. */
static inline double igrl_uniform(uint64_t k)
{
    return (double)(k >> 11) * (1.0 / 9007199254740992.0); /* 2**-53 */
}

#endif
