/* The rules of the cube world (spec sections 2 and 3), compiled: the tick, random placement,
 * a joining agent's random cell, and perception, over a batch of B worlds.
 *
 * This is the only implementation of the rules in the product; world_service/engine.py and
 * world_service/perception.py are thin wrappers that own the state as numpy arrays and hand
 * them to a Kernel once (the buffer protocol, no copy), so that a tick is one C call at any B.
 * The layout and every draw convention are those documented in engine.py's docstring; the
 * draws are protocol/draws.h, bit for bit protocol/draws.py.
 *
 * World b's state, in the arrays bound to the kernel:
 *   grid[b, cell]     int32  EMPTY, WALL, an agent id (>= 0) or CUBE_BASE + a cube id; the
 *                            grid is (W + 2) x (H + 2) cells, a ring of WALL around it
 *   agent_cell[b, a]  int64  padded cell of agent a, or NOT_ON_GRID
 *   cube_cell[b, c]   int64  padded cell of cube c, or NOT_ON_GRID while it waits
 *   left_tick[b, c], left_rank[b, c]  int64  when, and in which order, cube c left the grid
 * shared by the batch: agent_colour[a], agent_present[a], cube_colour[c], inner[cell], blank[cell]
 * (the grid with nothing on it), cell_x[cell] and cell_y[cell] (a cell's coordinates), seeds[b].
 *
 * A Kernel keeps a scratch area, so it is not re-entrant: one call at a time (it never
 * releases the GIL).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "buffers.h"
#include "draws.h"

#define EMPTY (-1)
#define WALL (-2)
#define CUBE_BASE (1 << 20)
#define NOT_ON_GRID (-1)
#define ABSENT (-1)
#define NO_ACTION (-1) /* an agent that does not act this tick: it stays put, can be pushed */
#define SMALL_SORT 32 /* lists up to this long are sorted by ranks, without a branch */

/* ------------------------------------------------------------------ directions */

/* dir(oa): the dominant axis; an exact diagonal turns clockwise-first (NE->N, SE->E...). */
static int64_t direction4_rule(int64_t dx, int64_t dy)
{
    int64_t ax = dx < 0 ? -dx : dx, ay = dy < 0 ? -dy : dy;
    if (ax > ay)
        return dx > 0 ? 1 : 3;
    if (ay > ax)
        return dy > 0 ? 2 : 0;
    if (dx == 0)
        return 0;
    if (dx > 0)
        return dy < 0 ? 0 : 1;
    return dy > 0 ? 2 : 3;
}

/* Whether an offset is within 22.5 deg of an axis: min(|dx|, |dy|) < tan(22.5 deg) max(|dx|,
 * |dy|), tan(22.5 deg) = sqrt(2) - 1, that is (min + max)^2 < 2 max^2.  Equality would need
 * sqrt(2) rational, so no whole offset lies on a sector boundary and the test is exact. */
static inline int near_axis(int64_t ax, int64_t ay)
{
    int64_t lo = ax < ay ? ax : ay, hi = ax < ay ? ay : ax;
    return (lo + hi) * (lo + hi) < 2 * hi * hi;
}

/* dir(cy), dir(cb): round(atan2(dx, -dy) / 45 deg) mod 8, in integers. */
static int64_t sector8_rule(int64_t dx, int64_t dy)
{
    int64_t ax = dx < 0 ? -dx : dx, ay = dy < 0 ? -dy : dy;
    if (ax == 0 && ay == 0)
        return 0;
    if (near_axis(ax, ay)) {
        if (ay > ax)
            return dy < 0 ? 0 : 4;
        return dx > 0 ? 2 : 6;
    }
    if (dx > 0)
        return dy < 0 ? 1 : 3;
    return dy > 0 ? 5 : 7;
}

/* The rules above read a few facts of the offset: the signs of dx and dy, which of |dx| and
 * |dy| is larger, whether the offset is near an axis.  The kernel computes those facts
 * without a branch (the offsets are data no branch predictor can guess, and a mispredicted
 * branch costs more than the whole rule) and looks the answer up in a table of 64 that the
 * rules themselves fill at import, from every offset in [-4, 4]^2 (which shows every
 * combination of facts), checking that the facts determine the answer. */
static int8_t DIRECTION4[64], SECTOR8[64];

static inline unsigned signs(int64_t dx, int64_t dy)
{
    return (unsigned)((dx > 0) | (dx < 0) << 1 | (dy > 0) << 2 | (dy < 0) << 3);
}

static inline unsigned direction4_facts(int64_t dx, int64_t dy)
{
    int64_t ax = dx < 0 ? -dx : dx, ay = dy < 0 ? -dy : dy;
    return signs(dx, dy) << 2 | (unsigned)(ax > ay) | (unsigned)(ay > ax) << 1;
}

static inline unsigned sector8_facts(int64_t dx, int64_t dy)
{
    int64_t ax = dx < 0 ? -dx : dx, ay = dy < 0 ? -dy : dy;
    return signs(dx, dy) << 2 | (unsigned)near_axis(ax, ay) | (unsigned)(ay > ax) << 1;
}

static inline int64_t direction4(int64_t dx, int64_t dy)
{
    return DIRECTION4[direction4_facts(dx, dy)];
}

static inline int64_t sector8(int64_t dx, int64_t dy)
{
    return SECTOR8[sector8_facts(dx, dy)];
}

static int fill_direction_tables(void)
{
    memset(DIRECTION4, -1, sizeof DIRECTION4);
    memset(SECTOR8, -1, sizeof SECTOR8);
    for (int64_t dx = -4; dx <= 4; dx++)
        for (int64_t dy = -4; dy <= 4; dy++) {
            int8_t *d = &DIRECTION4[direction4_facts(dx, dy)], *s = &SECTOR8[sector8_facts(dx, dy)];
            int8_t dv = (int8_t)direction4_rule(dx, dy), sv = (int8_t)sector8_rule(dx, dy);
            if ((*d != -1 && *d != dv) || (*s != -1 && *s != sv)) {
                PyErr_Format(PyExc_ImportError, "direction tables: the facts of (%lld, %lld) do not decide", (long long)dx,
                             (long long)dy);
                return -1;
            }
            *d = dv;
            *s = sv;
        }
    return 0;
}

/* ------------------------------------------------------------------ sorting */

typedef struct {
    uint64_t key;
    int64_t id;
} keyed;

static int keyed_cmp(const void *pa, const void *pb)
{
    const keyed *a = pa, *b = pb;
    if (a->key != b->key)
        return a->key < b->key ? -1 : 1;
    return (a->id > b->id) - (a->id < b->id);
}

/* By increasing key, ties by increasing id (ids are distinct): numpy's stable argsort of
 * the keys of ids listed in increasing order.  The keys are random, so every branch of an
 * insertion sort is a coin toss: short lists are ranked without a branch instead. */
static void sort_keyed(keyed *v, Py_ssize_t n)
{
    if (n > SMALL_SORT) {
        qsort(v, (size_t)n, sizeof *v, keyed_cmp);
        return;
    }
    /* The ids come in increasing order (move order: agent ids; fusions: candidates in the
     * order found; respawn: cube ids), so an item's rank is the number of items before it
     * with a key <= its own plus the number after it with a smaller key. */
    keyed sorted[SMALL_SORT];
    for (Py_ssize_t i = 0; i < n; i++) {
        const uint64_t key = v[i].key;
        Py_ssize_t rank = 0;
        for (Py_ssize_t j = 0; j < i; j++)
            rank += v[j].key <= key;
        for (Py_ssize_t j = i + 1; j < n; j++)
            rank += v[j].key < key;
        sorted[rank] = v[i];
    }
    memcpy(v, sorted, (size_t)n * sizeof *v);
}

static int i64_cmp(const void *pa, const void *pb)
{
    int64_t a = *(const int64_t *)pa, b = *(const int64_t *)pb;
    return (a > b) - (a < b);
}

static void sort_i64(int64_t *v, Py_ssize_t n)
{
    if (n > SMALL_SORT) {
        qsort(v, (size_t)n, sizeof *v, i64_cmp);
        return;
    }
    for (Py_ssize_t i = 1; i < n; i++) {
        int64_t x = v[i];
        Py_ssize_t j = i;
        while (j > 0 && v[j - 1] > x) {
            v[j] = v[j - 1];
            j--;
        }
        v[j] = x;
    }
}

/* The m-th (from 0) index not in `taken` (sorted, distinct, n of them); it is inserted there.
 * So the m-th free cell of a list in reading order costs O(objects), not O(cells). */
static int64_t take_mth_free(int64_t *taken, Py_ssize_t n, int64_t m)
{
    Py_ssize_t j = 0;
    while (j < n && taken[j] <= m) {
        m++;
        j++;
    }
    memmove(taken + j + 1, taken + j, (size_t)(n - j) * sizeof *taken);
    taken[j] = m;
    return m;
}

/* ------------------------------------------------------------------ the kernel object */

enum { V_GRID, V_AGENT_CELL, V_CUBE_CELL, V_LEFT_TICK, V_LEFT_RANK, V_AGENT_COLOUR, V_AGENT_PRESENT,
       V_CUBE_COLOUR, V_INNER, V_BLANK, V_CELL_X, V_CELL_Y, V_SEEDS, N_VIEWS };

typedef struct {
    PyObject_HEAD
    Py_buffer views[N_VIEWS];
    int n_views; /* how many of views[] are held */
    int ready;   /* initialised: the methods may run */
    Py_ssize_t B, A, C, W, H, pw, n_cells, n_inner;
    int32_t *grid;
    int64_t *agent_cell, *cube_cell, *left_tick, *left_rank;
    const int8_t *agent_colour, *cube_colour;
    const uint8_t *present, *inner;
    const int32_t *blank;
    const int64_t *cell_x, *cell_y; /* a cell's x and y (-1 and W or H on the wall ring) */
    int64_t steps[4];
    int needs_both;
    double reward;
    int64_t delay;
    uint64_t *prefix; /* [b * IGRL_N_STREAMS + stream] = key(seeds[b], stream) */
    /* scratch, sized for A agents and C cubes */
    keyed *order;          /* A: move order; fusion candidates by key */
    int64_t *cand;         /* 4 A: a1, c1, c2, a2 of each fusion candidate */
    uint8_t *fused;        /* A */
    uint8_t *cube_used;    /* C */
    keyed *due;            /* C: cubes waiting, by order of leaving */
    int64_t *taken;        /* A + C + 1: occupied cells, sorted */
    int64_t *ox, *oy;      /* A + C: positions for perception, grouped by kind and colour */
    int64_t *ids;          /* A + C: the ids of those objects */
    int64_t *roster;       /* A + C: ids of agents and cubes, listed once per call */
    Py_ssize_t n_present;  /* of roster, for a tick: the present agents, by id */
} Kernel;

static void kernel_release(Kernel *k)
{
    for (int i = 0; i < k->n_views; i++)
        PyBuffer_Release(&k->views[i]);
    k->n_views = 0;
    PyMem_Free(k->prefix);
    PyMem_Free(k->order);
    PyMem_Free(k->cand);
    PyMem_Free(k->fused);
    PyMem_Free(k->cube_used);
    PyMem_Free(k->due);
    PyMem_Free(k->taken);
    PyMem_Free(k->ox);
    PyMem_Free(k->oy);
    PyMem_Free(k->ids);
    PyMem_Free(k->roster);
    k->prefix = NULL;
    k->order = NULL;
    k->cand = NULL;
    k->fused = k->cube_used = NULL;
    k->due = NULL;
    k->taken = k->ox = k->oy = k->ids = k->roster = NULL;
}

static void kernel_dealloc(Kernel *k)
{
    kernel_release(k);
    Py_TYPE(k)->tp_free((PyObject *)k);
}

/* Zeroed scratch memory of n items (at least one). */
static void *scratch(Py_ssize_t n, size_t size)
{
    return PyMem_Calloc((size_t)(n > 0 ? n : 1), size);
}

static int kernel_init(Kernel *k, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"width", "height", "grid", "agent_cell", "cube_cell", "left_tick", "left_rank",
                            "agent_colour", "agent_present", "cube_colour", "inner", "blank", "cell_x",
                            "cell_y", "seeds",
                            "needs_both_colours", "fusion_reward", "respawn_delay", NULL};
    Py_ssize_t W, H;
    PyObject *obj[N_VIEWS];
    int needs_both;
    double reward;
    long long delay;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "nnOOOOOOOOOOOOOpdL", names, &W, &H, &obj[V_GRID],
                                     &obj[V_AGENT_CELL], &obj[V_CUBE_CELL], &obj[V_LEFT_TICK], &obj[V_LEFT_RANK],
                                     &obj[V_AGENT_COLOUR], &obj[V_AGENT_PRESENT], &obj[V_CUBE_COLOUR],
                                     &obj[V_INNER], &obj[V_BLANK], &obj[V_CELL_X], &obj[V_CELL_Y], &obj[V_SEEDS],
                                     &needs_both, &reward, &delay))
        return -1;
    kernel_release(k);
    k->ready = 0;
    if (W < 3 || H < 3) {
        PyErr_Format(PyExc_ValueError, "the grid is %zdx%zd; it must be at least 3x3", W, H);
        return -1;
    }
    k->W = W;
    k->H = H;
    k->pw = W + 2;
    k->n_cells = (W + 2) * (H + 2);
    k->n_inner = (W - 2) * (H - 2);
    Py_buffer *v = k->views;
    /* The roster sizes and the batch come from the shared arrays. */
    if (PyObject_GetBuffer(obj[V_SEEDS], &v[V_SEEDS], PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    k->B = v[V_SEEDS].len / 8;
    PyBuffer_Release(&v[V_SEEDS]);
    if (PyObject_GetBuffer(obj[V_AGENT_COLOUR], &v[V_AGENT_COLOUR], PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    k->A = v[V_AGENT_COLOUR].len;
    PyBuffer_Release(&v[V_AGENT_COLOUR]);
    if (PyObject_GetBuffer(obj[V_CUBE_COLOUR], &v[V_CUBE_COLOUR], PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    k->C = v[V_CUBE_COLOUR].len;
    PyBuffer_Release(&v[V_CUBE_COLOUR]);
    const Py_ssize_t B = k->B, A = k->A, C = k->C, n_cells = k->n_cells;
    struct {
        const char *name;
        char kind;
        Py_ssize_t size, n;
        int writable;
    } spec[N_VIEWS] = {
        [V_GRID] = {"grid", 'i', 4, B * n_cells, 1},
        [V_AGENT_CELL] = {"agent_cell", 'i', 8, B * A, 1},
        [V_CUBE_CELL] = {"cube_cell", 'i', 8, B * C, 1},
        [V_LEFT_TICK] = {"left_tick", 'i', 8, B * C, 1},
        [V_LEFT_RANK] = {"left_rank", 'i', 8, B * C, 1},
        [V_AGENT_COLOUR] = {"agent_colour", 'i', 1, A, 0},
        [V_AGENT_PRESENT] = {"agent_present", 'b', 1, A, 0},
        [V_CUBE_COLOUR] = {"cube_colour", 'i', 1, C, 0},
        [V_INNER] = {"inner", 'b', 1, n_cells, 0},
        [V_BLANK] = {"blank", 'i', 4, n_cells, 0},
        [V_CELL_X] = {"cell_x", 'i', 8, n_cells, 0},
        [V_CELL_Y] = {"cell_y", 'i', 8, n_cells, 0},
        [V_SEEDS] = {"seeds", 'u', 8, B, 0},
    };
    for (int i = 0; i < N_VIEWS; i++) {
        if (igrl_get_view(obj[i], &v[i], spec[i].name, spec[i].kind, spec[i].size, spec[i].n, spec[i].writable) < 0)
            return -1;
        k->n_views = i + 1;
    }
    k->grid = v[V_GRID].buf;
    k->agent_cell = v[V_AGENT_CELL].buf;
    k->cube_cell = v[V_CUBE_CELL].buf;
    k->left_tick = v[V_LEFT_TICK].buf;
    k->left_rank = v[V_LEFT_RANK].buf;
    k->agent_colour = v[V_AGENT_COLOUR].buf;
    k->present = v[V_AGENT_PRESENT].buf;
    k->cube_colour = v[V_CUBE_COLOUR].buf;
    k->inner = v[V_INNER].buf;
    k->blank = v[V_BLANK].buf;
    k->cell_x = v[V_CELL_X].buf;
    k->cell_y = v[V_CELL_Y].buf;
    for (Py_ssize_t a = 0; a < A; a++)
        if (k->agent_colour[a] != 0 && k->agent_colour[a] != 1) {
            PyErr_Format(PyExc_ValueError, "agent %zd has colour %d; colours are 0 (yellow) and 1 (blue)", a,
                         (int)k->agent_colour[a]);
            return -1;
        }
    for (Py_ssize_t c = 0; c < C; c++)
        if (k->cube_colour[c] != 0 && k->cube_colour[c] != 1) {
            PyErr_Format(PyExc_ValueError, "cube %zd has colour %d; colours are 0 (yellow) and 1 (blue)", c,
                         (int)k->cube_colour[c]);
            return -1;
        }
    k->steps[0] = -k->pw;
    k->steps[1] = 1;
    k->steps[2] = k->pw;
    k->steps[3] = -1;
    k->needs_both = needs_both;
    k->reward = reward;
    k->delay = delay;
    k->prefix = scratch(B * IGRL_N_STREAMS, sizeof *k->prefix);
    k->order = scratch(A, sizeof *k->order);
    k->cand = scratch(4 * A, sizeof *k->cand);
    k->fused = scratch(A, 1);
    k->cube_used = scratch(C, 1);
    k->due = scratch(C, sizeof *k->due);
    k->taken = scratch(A + C + 1, sizeof *k->taken);
    k->ox = scratch(A + C, sizeof *k->ox);
    k->oy = scratch(A + C, sizeof *k->oy);
    k->ids = scratch(A + C, sizeof *k->ids);
    k->roster = scratch(A + C, sizeof *k->roster);
    if (!k->prefix || !k->order || !k->cand || !k->fused || !k->cube_used || !k->due || !k->taken || !k->ox ||
        !k->oy || !k->ids || !k->roster) {
        PyErr_NoMemory();
        return -1;
    }
    const uint64_t *seeds = v[V_SEEDS].buf;
    for (Py_ssize_t b = 0; b < B; b++) {
        uint64_t h = igrl_key(seeds[b]);
        for (int s = 0; s < IGRL_N_STREAMS; s++)
            k->prefix[b * IGRL_N_STREAMS + s] = igrl_extend(h, (uint64_t)s);
    }
    k->ready = 1;
    return 0;
}

/* key(seed_b, stream, tick) */
static inline uint64_t tick_key(const Kernel *k, Py_ssize_t b, int stream, int64_t tick)
{
    return igrl_extend(k->prefix[b * IGRL_N_STREAMS + stream], (uint64_t)tick);
}

/* Position in reading order of an inner cell among the inner cells, and back. */
static inline int64_t inner_index(const Kernel *k, int64_t cell)
{
    return (cell / k->pw - 2) * (k->W - 2) + (cell % k->pw - 2);
}

static inline int64_t inner_cell(const Kernel *k, int64_t i)
{
    return (i / (k->W - 2) + 2) * k->pw + i % (k->W - 2) + 2;
}

/* Position in reading order of an on-grid cell among the W x H cells, and back. */
static inline int64_t grid_index(const Kernel *k, int64_t cell)
{
    return (cell / k->pw - 1) * k->W + (cell % k->pw - 1);
}

static inline int64_t grid_cell(const Kernel *k, int64_t i)
{
    return (i / k->W + 1) * k->pw + i % k->W + 1;
}

/* ------------------------------------------------------------------ one tick */

/* Step 1: fusion candidates of world b, taken in random order, dropping any that shares a
 * cube with one already taken (two never share an agent).  Returns the fusions taken. */
static int64_t fuse(Kernel *k, Py_ssize_t b, int64_t tick, const int64_t *act, double *rewards)
{
    const Py_ssize_t A = k->A;
    int32_t *g = k->grid + b * k->n_cells;
    int64_t *ac = k->agent_cell + b * A, *cc = k->cube_cell + b * k->C;
    int64_t *cand = k->cand;
    Py_ssize_t n = 0;
    if (k->C < 2)
        return 0;
    for (Py_ssize_t i = 0; i < k->n_present; i++) {
        int64_t a = k->roster[i], d = act[a], cell = ac[a];
        /* Each candidate is enumerated once, from its west or north agent (action E or S). */
        if (cell == NOT_ON_GRID || d == NO_ACTION)
            continue;
        int64_t s = k->steps[d];
        int32_t v1 = g[cell + s], v2, v3;
        /* One test, so one branch, and one that is seldom taken. */
        if ((((uint64_t)d - 1) > 1) | (v1 < CUBE_BASE))
            continue;
        v2 = g[cell + 2 * s]; /* v1 is a cube, on an inner cell: this is on the grid */
        if (v2 < CUBE_BASE)
            continue;
        v3 = g[cell + 3 * s];
        if (v3 < 0 || v3 >= CUBE_BASE)
            continue;
        if (k->cube_colour[v1 - CUBE_BASE] == k->cube_colour[v2 - CUBE_BASE] || act[v3] != (d + 2) % 4)
            continue;
        if (k->needs_both && k->agent_colour[v3] == k->agent_colour[a])
            continue;
        cand[4 * n] = a;
        cand[4 * n + 1] = v1 - CUBE_BASE;
        cand[4 * n + 2] = v2 - CUBE_BASE;
        cand[4 * n + 3] = v3;
        n++;
    }
    if (n == 0)
        return 0;
    /* order[i].id is the candidate's index; by increasing key(s, FUSION_ORDER, t, a1). */
    keyed *order = k->order;
    if (n == 1) {
        order[0].id = 0;
    } else {
        uint64_t h = tick_key(k, b, IGRL_FUSION_ORDER, tick);
        for (Py_ssize_t i = 0; i < n; i++) {
            order[i].key = igrl_extend(h, (uint64_t)cand[4 * i]);
            order[i].id = i;
        }
        sort_keyed(order, n);
    }
    int64_t rank = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        const int64_t *f = cand + 4 * order[i].id;
        int64_t a1 = f[0], c1 = f[1], c2 = f[2], a2 = f[3];
        if (k->cube_used[c1] || k->cube_used[c2])
            continue;
        k->cube_used[c1] = k->cube_used[c2] = 1;
        rewards[a1] += k->reward;
        rewards[a2] += k->reward;
        k->fused[a1] = k->fused[a2] = 1;
        /* The cubes leave the grid west/north one first, fusions in the order taken. */
        int64_t c[2] = {c1, c2};
        for (int j = 0; j < 2; j++) {
            g[cc[c[j]]] = EMPTY;
            cc[c[j]] = NOT_ON_GRID;
            k->left_tick[b * k->C + c[j]] = tick;
            k->left_rank[b * k->C + c[j]] = 2 * rank + j;
        }
        rank++;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        const int64_t *f = cand + 4 * i;
        k->cube_used[f[1]] = k->cube_used[f[2]] = 0;
    }
    return rank;
}

/* Step 2: the agents that did not fuse act one at a time, by increasing
 * key(s, MOVE_ORDER, t, id), each pushing the run of objects before it. */
static void move(Kernel *k, Py_ssize_t b, int64_t tick, const int64_t *act)
{
    const Py_ssize_t A = k->A;
    int32_t *g = k->grid + b * k->n_cells;
    int64_t *ac = k->agent_cell + b * A, *cc = k->cube_cell + b * k->C;
    keyed *order = k->order;
    uint64_t h = tick_key(k, b, IGRL_MOVE_ORDER, tick);
    const Py_ssize_t n = k->n_present;
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t a = k->roster[i];
        order[i].key = igrl_extend(h, (uint64_t)a);
        order[i].id = a;
    }
    sort_keyed(order, n);
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t a = order[i].id, here = ac[a];
        if (k->fused[a] || here == NOT_ON_GRID || act[a] == NO_ACTION)
            continue;
        int64_t s = k->steps[act[a]], cur = here + s;
        int32_t v;
        int ok = 1;
        /* The run of occupied cells from here + s; a cube of it must not land on a border cell.
         * The wall ring ends every run. */
        while ((v = g[cur]) >= 0) {
            if (v >= CUBE_BASE && !k->inner[cur + s]) {
                ok = 0;
                break;
            }
            cur += s;
        }
        if (!ok || v != EMPTY)
            continue;
        for (int64_t p = cur - s; p != here; p -= s) { /* from the far end of the run */
            v = g[p];
            g[p + s] = v;
            if (v >= CUBE_BASE)
                cc[v - CUBE_BASE] += s;
            else
                ac[v] += s;
        }
        g[here + s] = (int32_t)a;
        g[here] = EMPTY;
        ac[a] += s;
    }
}

/* The occupied cells of world b as sorted positions: among inner cells (inner_only) or among
 * all cells of the grid.  Returns how many. */
static Py_ssize_t occupied(Kernel *k, Py_ssize_t b, int inner_only)
{
    const int64_t *ac = k->agent_cell + b * k->A, *cc = k->cube_cell + b * k->C;
    Py_ssize_t n = 0;
    for (Py_ssize_t a = 0; a < k->A; a++) {
        int64_t cell = ac[a];
        if (cell == NOT_ON_GRID)
            continue;
        if (!inner_only)
            k->taken[n++] = grid_index(k, cell);
        else if (k->inner[cell])
            k->taken[n++] = inner_index(k, cell);
    }
    for (Py_ssize_t c = 0; c < k->C; c++)
        if (cc[c] != NOT_ON_GRID)
            k->taken[n++] = inner_only ? inner_index(k, cc[c]) : grid_index(k, cc[c]);
    sort_i64(k->taken, n);
    return n;
}

/* Step 3: the cubes due at the end of tick t come back, in the order they left, each on the
 * m-th still empty inner cell (reading order), m = floor(u * cells still empty). */
static void respawn(Kernel *k, Py_ssize_t b, int64_t tick)
{
    const Py_ssize_t C = k->C;
    int64_t *cc = k->cube_cell + b * C;
    const int64_t *lt = k->left_tick + b * C, *lr = k->left_rank + b * C;
    keyed *due = k->due;
    Py_ssize_t n = 0;
    for (Py_ssize_t c = 0; c < C; c++)
        if (cc[c] == NOT_ON_GRID && lt[c] + k->delay <= tick) {
            due[n].key = (uint64_t)(lt[c] * (2 * C) + lr[c]);
            due[n].id = c;
            n++;
        }
    if (n == 0)
        return;
    sort_keyed(due, n);
    Py_ssize_t n_taken = occupied(k, b, 1);
    int64_t empty = k->n_inner - n_taken;
    uint64_t h = tick_key(k, b, IGRL_RESPAWN, tick);
    int32_t *g = k->grid + b * k->n_cells;
    for (Py_ssize_t r = 0; r < n && empty > 0; r++, empty--) { /* with no empty inner cell, the rest wait */
        int64_t c = due[r].id;
        int64_t m = (int64_t)(igrl_uniform(igrl_extend(h, (uint64_t)c)) * (double)empty);
        int64_t cell = inner_cell(k, take_mth_free(k->taken, n_taken++, m));
        g[cell] = CUBE_BASE + (int32_t)c;
        cc[c] = cell;
    }
}

static int get_int64s(PyObject *obj, Py_buffer *view, const char *name, Py_ssize_t n, int writable)
{
    return igrl_get_view(obj, view, name, 'i', 8, n, writable);
}

PyDoc_STRVAR(step_doc, "step(tick, actions, rewards, fusions)\n--\n\n"
                       "One tick of spec section 2 in every world.  actions: (B, A) int64, indices 0..3 "
                       "or NO_ACTION (-1) for an agent that does not act this tick (those of absent agents "
                       "are ignored); rewards (B, A) float64 and fusions (B,) int64 "
                       "are written.  Refuses bad actions before anything moves.");

static PyObject *kernel_step(Kernel *k, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t tick;
    if (igrl_ready(k->ready) < 0 || igrl_nargs(nargs, 4, "step(tick, actions, rewards, fusions)") < 0
        || igrl_int64(args[0], &tick) < 0)
        return NULL;
    const Py_ssize_t B = k->B, A = k->A;
    Py_buffer va, vr, vf;
    if (igrl_get_view(args[1], &va, "actions", 'i', 8, B * A, 0) < 0)
        return NULL;
    if (igrl_get_view(args[2], &vr, "rewards", 'f', 8, B * A, 1) < 0) {
        PyBuffer_Release(&va);
        return NULL;
    }
    if (get_int64s(args[3], &vf, "fusions", B, 1) < 0) {
        PyBuffer_Release(&va);
        PyBuffer_Release(&vr);
        return NULL;
    }
    const int64_t *actions = va.buf;
    double *rewards = vr.buf;
    int64_t *fusions = vf.buf;
    int bad = 0;
    for (Py_ssize_t b = 0; b < B; b++)
        for (Py_ssize_t a = 0; a < A; a++)
            bad |= k->present[a] & ((uint64_t)(actions[b * A + a] - NO_ACTION) > 3 - NO_ACTION);
    if (bad) {
        PyBuffer_Release(&va);
        PyBuffer_Release(&vr);
        PyBuffer_Release(&vf);
        PyErr_SetString(PyExc_ValueError, "actions must be 0 (N), 1 (E), 2 (S), 3 (W) or NO_ACTION (-1)");
        return NULL;
    }
    k->n_present = 0;
    for (Py_ssize_t a = 0; a < A; a++)
        if (k->present[a])
            k->roster[k->n_present++] = a;
    for (Py_ssize_t b = 0; b < B; b++) {
        const int64_t *act = actions + b * A;
        double *rw = rewards + b * A;
        for (Py_ssize_t a = 0; a < A; a++)
            rw[a] = 0.0;
        memset(k->fused, 0, (size_t)A);
        fusions[b] = fuse(k, b, tick, act, rw);
        move(k, b, tick, act);
        respawn(k, b, tick);
    }
    PyBuffer_Release(&va);
    PyBuffer_Release(&vr);
    PyBuffer_Release(&vf);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ placement */

PyDoc_STRVAR(place_doc, "place(tick)\n--\n\n"
                        "Spec 5's random placement in every world: cubes by id on the m-th empty inner cell "
                        "(PLACE_CUBE), then present agents by id on the m-th empty cell (PLACE_AGENT).");

static PyObject *kernel_place(Kernel *k, PyObject *arg)
{
    int64_t tick;
    if (igrl_ready(k->ready) < 0 || igrl_int64(arg, &tick) < 0)
        return NULL;
    const Py_ssize_t A = k->A, C = k->C;
    Py_ssize_t n_present = 0;
    for (Py_ssize_t a = 0; a < A; a++)
        n_present += k->present[a] != 0;
    if (C > k->n_inner || n_present + C > k->W * k->H) {
        PyErr_SetString(PyExc_ValueError, "no free cell left to place an object on");
        return NULL;
    }
    for (Py_ssize_t b = 0; b < k->B; b++) {
        int32_t *g = k->grid + b * k->n_cells;
        int64_t *ac = k->agent_cell + b * A, *cc = k->cube_cell + b * C;
        memcpy(g, k->blank, (size_t)k->n_cells * sizeof *g);
        for (Py_ssize_t a = 0; a < A; a++)
            ac[a] = NOT_ON_GRID;
        uint64_t h = tick_key(k, b, IGRL_PLACE_CUBE, tick);
        for (Py_ssize_t c = 0; c < C; c++) {
            int64_t m = (int64_t)(igrl_uniform(igrl_extend(h, (uint64_t)c)) * (double)(k->n_inner - c));
            int64_t cell = inner_cell(k, take_mth_free(k->taken, c, m));
            g[cell] = CUBE_BASE + (int32_t)c;
            cc[c] = cell;
        }
        for (Py_ssize_t c = 0; c < C; c++) /* the same cells, as positions among all cells */
            k->taken[c] = grid_index(k, inner_cell(k, k->taken[c]));
        h = tick_key(k, b, IGRL_PLACE_AGENT, tick);
        Py_ssize_t n = C;
        for (Py_ssize_t a = 0; a < A; a++) {
            if (!k->present[a])
                continue;
            int64_t m = (int64_t)(igrl_uniform(igrl_extend(h, (uint64_t)a)) * (double)(k->W * k->H - n));
            int64_t cell = grid_cell(k, take_mth_free(k->taken, n++, m));
            g[cell] = (int32_t)a;
            ac[a] = cell;
        }
    }
    Py_RETURN_NONE;
}

PyDoc_STRVAR(random_cells_doc, "random_cells(tick, agent, cells)\n--\n\n"
                               "The cell a joining agent `agent` takes in each world: the m-th empty cell, "
                               "m = floor(u * empty cells), u from key(s, PLACE_AGENT, tick, agent); "
                               "written to cells (B,) int64.  Nothing else changes.");

static PyObject *kernel_random_cells(Kernel *k, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t tick, agent;
    if (igrl_ready(k->ready) < 0 || igrl_nargs(nargs, 3, "random_cells(tick, agent, cells)") < 0
        || igrl_int64(args[0], &tick) < 0
        || igrl_int64(args[1], &agent) < 0)
        return NULL;
    Py_buffer vc;
    if (get_int64s(args[2], &vc, "cells", k->B, 1) < 0)
        return NULL;
    int64_t *cells = vc.buf;
    for (Py_ssize_t b = 0; b < k->B; b++) {
        Py_ssize_t n = occupied(k, b, 0);
        if (n >= k->W * k->H) {
            PyBuffer_Release(&vc);
            PyErr_SetString(PyExc_ValueError, "no free cell left to place an object on");
            return NULL;
        }
        uint64_t h = tick_key(k, b, IGRL_PLACE_AGENT, tick);
        int64_t m = (int64_t)(igrl_uniform(igrl_extend(h, (uint64_t)agent)) * (double)(k->W * k->H - n));
        cells[b] = grid_cell(k, take_mth_free(k->taken, n, m));
    }
    PyBuffer_Release(&vc);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ perception */

PyDoc_STRVAR(perceive_doc, "perceive(out)\n--\n\n"
                           "Every agent's perception (spec section 3) as its raw index, into out (B, A) int64; "
                           "ABSENT (-1) for a slot not in the world.");

/* The nearest of n positions to (x, y): its index, the lowest on ties, or -1 when n = 0.
 * Branch-free, so that it runs at the speed of the arithmetic whatever the positions. */
static inline Py_ssize_t nearest(const int64_t *xs, const int64_t *ys, Py_ssize_t n, int64_t x, int64_t y)
{
    int64_t best = INT64_MAX;
    Py_ssize_t which = -1;
    for (Py_ssize_t j = 0; j < n; j++) {
        int64_t dx = xs[j] - x, dy = ys[j] - y, d2 = dx * dx + dy * dy;
        int closer = d2 < best;
        best = closer ? d2 : best;
        which = closer ? j : which;
    }
    return which;
}

/* The same, and whether one of the positions is on the 8 cells around (x, y). */
static inline Py_ssize_t nearest_and_near(const int64_t *xs, const int64_t *ys, Py_ssize_t n, int64_t x, int64_t y,
                                          int64_t *near)
{
    int64_t best = INT64_MAX, around = 0;
    Py_ssize_t which = -1;
    for (Py_ssize_t j = 0; j < n; j++) {
        int64_t dx = xs[j] - x, dy = ys[j] - y, d2 = dx * dx + dy * dy;
        int closer = d2 < best;
        best = closer ? d2 : best;
        which = closer ? j : which;
        around |= d2 <= 2; /* an object is never on the agent's own cell */
    }
    *near = around;
    return which;
}

static PyObject *kernel_perceive(Kernel *k, PyObject *arg)
{
    if (igrl_ready(k->ready) < 0)
        return NULL;
    const Py_ssize_t B = k->B, A = k->A, C = k->C;
    Py_buffer vo;
    if (get_int64s(arg, &vo, "out", B * A, 1) < 0)
        return NULL;
    int64_t *out = vo.buf;
    int64_t *ox = k->ox, *oy = k->oy, *ids = k->ids, *roster = k->roster;
    /* The roster, once for the batch: present yellow agents, present blue agents, yellow
     * cubes, blue cubes, absent agents; list g is roster[listed[g] .. listed[g + 1]). */
    Py_ssize_t listed[6], n = 0;
    for (int colour = 0; colour < 2; colour++) {
        listed[colour] = n;
        for (Py_ssize_t a = 0; a < A; a++)
            if (k->present[a] && k->agent_colour[a] == colour)
                roster[n++] = a;
    }
    for (int colour = 0; colour < 2; colour++) {
        listed[2 + colour] = n;
        for (Py_ssize_t c = 0; c < C; c++)
            if (k->cube_colour[c] == colour)
                roster[n++] = c;
    }
    listed[4] = n;
    for (Py_ssize_t a = 0; a < A; a++)
        if (!k->present[a])
            roster[n++] = a;
    listed[5] = n;
    for (Py_ssize_t b = 0; b < B; b++) {
        const int64_t *ac = k->agent_cell + b * A, *cc = k->cube_cell + b * C;
        /* Positions of the objects on the grid, in the roster's order; group g (yellow agents,
         * blue agents, yellow cubes, blue cubes) is [first[g], first[g + 1]). */
        Py_ssize_t first[5], m = 0;
        for (int g = 0; g < 4; g++) {
            first[g] = m;
            const int64_t *cells = g < 2 ? ac : cc;
            for (Py_ssize_t r = listed[g]; r < listed[g + 1]; r++) {
                int64_t id = roster[r], cell = cells[id];
                if (cell == NOT_ON_GRID) { /* a waiting cube, or an agent not placed yet */
                    if (g < 2)
                        out[b * A + id] = ABSENT;
                    continue;
                }
                ox[m] = k->cell_x[cell];
                oy[m] = k->cell_y[cell];
                ids[m++] = id;
            }
        }
        first[4] = m;
        for (Py_ssize_t r = listed[4]; r < listed[5]; r++)
            out[b * A + roster[r]] = ABSENT;
        for (Py_ssize_t i = 0; i < first[2]; i++) {
            const int64_t x = ox[i], y = oy[i];
            const int other = i < first[1]; /* the group of the other colour's agents */
            int64_t oa, sector[2], near[2];
            /* No object of a kind on the grid: direction N (0), not near. */
            const Py_ssize_t o = first[other], j = nearest(ox + o, oy + o, first[other + 1] - o, x, y);
            oa = j < 0 ? 0 : direction4(ox[o + j] - x, oy[o + j] - y);
            for (int colour = 0; colour < 2; colour++) {
                const Py_ssize_t g = first[2 + colour];
                const Py_ssize_t c = nearest_and_near(ox + g, oy + g, first[3 + colour] - g, x, y, &near[colour]);
                sector[colour] = c < 0 ? 0 : sector8(ox[g + c] - x, oy[g + c] - y);
            }
            /* The raw index of protocol/observations.py. */
            out[b * A + ids[i]] = (((oa * 8 + sector[0]) * 8 + sector[1]) * 2 + near[0]) * 2 + near[1];
        }
    }
    PyBuffer_Release(&vo);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ the module */

static PyMethodDef kernel_methods[] = {
    {"step", (PyCFunction)(void (*)(void))kernel_step, METH_FASTCALL, step_doc},
    {"place", (PyCFunction)kernel_place, METH_O, place_doc},
    {"random_cells", (PyCFunction)(void (*)(void))kernel_random_cells, METH_FASTCALL, random_cells_doc},
    {"perceive", (PyCFunction)kernel_perceive, METH_O, perceive_doc},
    {NULL, NULL, 0, NULL},
};

PyDoc_STRVAR(kernel_doc, "Kernel(width, height, grid, agent_cell, cube_cell, left_tick, left_rank, agent_colour, "
                         "agent_present, cube_colour, inner, blank, cell_x, cell_y, seeds, needs_both_colours, fusion_reward, "
                         "respawn_delay)\n--\n\n"
                         "The rules over the batch whose state is in these arrays (held, never copied).");

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "world_service._kernel.Kernel",
    .tp_basicsize = sizeof(Kernel),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = kernel_doc,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)kernel_init,
    .tp_dealloc = (destructor)kernel_dealloc,
    .tp_methods = kernel_methods,
};

/* Scalar entry points, for the tests: the very functions the kernel uses. */

static PyObject *py_direction4(PyObject *self, PyObject *args)
{
    long long dx, dy;
    if (!PyArg_ParseTuple(args, "LL", &dx, &dy))
        return NULL;
    return PyLong_FromLongLong(direction4(dx, dy));
}

static PyObject *py_sector8(PyObject *self, PyObject *args)
{
    long long dx, dy;
    if (!PyArg_ParseTuple(args, "LL", &dx, &dy))
        return NULL;
    return PyLong_FromLongLong(sector8(dx, dy));
}

static PyObject *py_key(PyObject *self, PyObject *args)
{
    Py_ssize_t n = PyTuple_GET_SIZE(args);
    if (n < 1) {
        PyErr_SetString(PyExc_TypeError, "key(seed, *counters)");
        return NULL;
    }
    uint64_t h = igrl_key(PyLong_AsUnsignedLongLongMask(PyTuple_GET_ITEM(args, 0)));
    for (Py_ssize_t i = 1; i < n; i++)
        h = igrl_extend(h, PyLong_AsUnsignedLongLongMask(PyTuple_GET_ITEM(args, i)));
    if (PyErr_Occurred())
        return NULL;
    return PyLong_FromUnsignedLongLong(h);
}

static PyObject *py_uniform(PyObject *self, PyObject *arg)
{
    uint64_t k = PyLong_AsUnsignedLongLongMask(arg);
    if (PyErr_Occurred())
        return NULL;
    return PyFloat_FromDouble(igrl_uniform(k));
}

static PyMethodDef module_methods[] = {
    {"direction4", py_direction4, METH_VARARGS, "direction4(dx, dy): dir(oa) of an offset, as the kernel computes it"},
    {"sector8", py_sector8, METH_VARARGS, "sector8(dx, dy): dir(cy) of an offset, as the kernel computes it"},
    {"key", py_key, METH_VARARGS, "key(seed, *counters): protocol.draws.key as the kernel computes it"},
    {"uniform", py_uniform, METH_O, "uniform(k): protocol.draws.uniform as the kernel computes it"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "world_service._kernel",
    .m_doc = "The rules of the cube world, compiled (see world_service/_kernel.c).",
    .m_size = -1,
    .m_methods = module_methods,
};

PyMODINIT_FUNC PyInit__kernel(void)
{
    if (fill_direction_tables() < 0 || PyType_Ready(&KernelType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&kernel_module);
    if (!m)
        return NULL;
    Py_INCREF(&KernelType);
    if (PyModule_AddObject(m, "Kernel", (PyObject *)&KernelType) < 0 ||
        PyModule_AddIntConstant(m, "EMPTY", EMPTY) < 0 || PyModule_AddIntConstant(m, "WALL", WALL) < 0 ||
        PyModule_AddIntConstant(m, "CUBE_BASE", CUBE_BASE) < 0 ||
        PyModule_AddIntConstant(m, "NOT_ON_GRID", NOT_ON_GRID) < 0 ||
        PyModule_AddIntConstant(m, "ABSENT", ABSENT) < 0 || PyModule_AddIntConstant(m, "NO_ACTION", NO_ACTION) < 0 ||
        PyModule_AddIntConstant(m, "MOVE_ORDER", IGRL_MOVE_ORDER) < 0 ||
        PyModule_AddIntConstant(m, "FUSION_ORDER", IGRL_FUSION_ORDER) < 0 ||
        PyModule_AddIntConstant(m, "RESPAWN", IGRL_RESPAWN) < 0 ||
        PyModule_AddIntConstant(m, "PLACE_CUBE", IGRL_PLACE_CUBE) < 0 ||
        PyModule_AddIntConstant(m, "PLACE_AGENT", IGRL_PLACE_AGENT) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
