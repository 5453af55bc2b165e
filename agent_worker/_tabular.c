/* The hot path of igrl's tabular learners (agent_worker/learners.py), compiled once.
 *
 * A Tabular object is bound to the numpy arrays a learner of N agents (rows) owns and reads
 * and writes them in place: act() draws a_t ~ softmax(theta[s_t]) for every agent, and
 * observe() and begin_try() update OLPOMDP's unrolled trace (docs/learner.md):
 *
 *     z_t     = w_t A,                  A = sum_u g_u / w_u          w_t = beta^(t - t0)
 *     theta_t = theta0 + alpha (E_t A - B),  E_t = sum_{u<t} r_{u+1} w_u,  B = sum_u (g_u / w_u) E_u
 *
 * A row holds theta0, A and B side by side (3 x n_actions doubles).  Every operation is the
 * elementwise expression of learners.py, in the same order (no contraction into fused
 * multiply-adds: -ffp-contract=off), so a row's numbers do not depend on N: an agent alone in a
 * worker process computes what its in-process twin computes, bit for bit.
 *
 * Modes: FROZEN (a table, rows of n_actions), OLPOMDP (rows of 3 x n_actions), UNIFORM (no
 * table: every action 1/n_actions).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "buffers.h"
#include "draws.h"

enum { FROZEN = 0, OLPOMDP = 1, UNIFORM = 2 };
#define MAX_ACTIONS 16
#define CANCELLATION_BOUND 1e6

enum {
    V_TABLE,      /* (N * n_obs, width) float64: FROZEN width n_act; OLPOMDP width 3 * n_act */
    V_WRITTEN,    /* (N * n_obs,) bool: rows written this epoch (OLPOMDP) */
    V_DIRTY,      /* (N * n_obs,) int64: the written rows, in the order first written (OLPOMDP) */
    V_E,          /* (N,) float64: E of each agent's epoch */
    V_EPOCH,      /* (N,) int64: first tick of each agent's epoch */
    V_W,          /* (N,) float64: w_t of the tick acted on */
    V_POWERS,     /* (L,) float64: beta ** k */
    V_PREFIX,     /* (N,) uint64: key(seed, ACTION, agent id) */
    V_OBS,        /* (N,) int64: the observations acted on */
    V_ACTIONS,    /* (N,) int64: the actions drawn */
    V_PI,         /* (N, n_act) float64: the probabilities they were drawn from */
    V_LAST_GRAD,  /* (N, n_act) float64: the last gradient (the trace when beta = 0) */
    N_VIEWS
};

typedef struct {
    PyObject_HEAD
    int mode;
    Py_ssize_t N, n_obs, n_act, width, L;
    double alpha, beta, scale; /* scale: FROZEN preferences are row * scale (1 / temperature) */
    Py_ssize_t n_dirty;
    Py_buffer views[N_VIEWS];
    int bound[N_VIEWS];
    int ready; /* initialised: the methods may run */
} Tabular;

static void tabular_release(Tabular *t)
{
    for (int v = 0; v < N_VIEWS; v++)
        if (t->bound[v]) {
            PyBuffer_Release(&t->views[v]);
            t->bound[v] = 0;
        }
}

static void tabular_dealloc(Tabular *t)
{
    tabular_release(t);
    Py_TYPE(t)->tp_free((PyObject *)t);
}

static int bind(Tabular *t, int v, PyObject *obj, const char *name, char kind, Py_ssize_t size, Py_ssize_t n)
{
    if (igrl_get_view(obj, &t->views[v], name, kind, size, n, 1) < 0)
        return -1;
    t->bound[v] = 1;
    return 0;
}

#define BUF(t, v, type) ((type *)(t)->views[v].buf)

static int tabular_init(Tabular *t, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"mode", "n", "n_obs", "n_actions", "alpha", "beta", "scale", "table", "written",
                            "dirty", "e", "epoch", "w", "powers", "prefix", "obs", "actions", "pi", "last_grad", NULL};
    int mode;
    Py_ssize_t N, n_obs, n_act;
    double alpha, beta, scale;
    PyObject *obj[N_VIEWS];
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "innndddOOOOOOOOOOOO", names, &mode, &N, &n_obs, &n_act, &alpha,
                                     &beta, &scale, &obj[V_TABLE], &obj[V_WRITTEN], &obj[V_DIRTY], &obj[V_E], &obj[V_EPOCH],
                                     &obj[V_W], &obj[V_POWERS], &obj[V_PREFIX], &obj[V_OBS], &obj[V_ACTIONS],
                                     &obj[V_PI], &obj[V_LAST_GRAD]))
        return -1;
    tabular_release(t);
    t->ready = 0;
    if (mode < FROZEN || mode > UNIFORM || N < 0 || n_obs < 1 || n_act < 2 || n_act > MAX_ACTIONS) {
        PyErr_SetString(PyExc_ValueError, "a tabular learner needs a mode, N >= 0, n_obs >= 1, 2..16 actions");
        return -1;
    }
    t->mode = mode;
    t->N = N;
    t->n_obs = n_obs;
    t->n_act = n_act;
    t->width = mode == OLPOMDP ? 3 * n_act : n_act;
    t->alpha = alpha;
    t->beta = beta;
    t->scale = scale;
    t->n_dirty = 0;
    Py_ssize_t rows = mode == UNIFORM ? 0 : N * n_obs, state_rows = mode == OLPOMDP ? N * n_obs : 0;
    Py_ssize_t L = PyObject_Length(obj[V_POWERS]);
    if (L < 1) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "powers: at least beta ** 0");
        return -1;
    }
    t->L = L;
    if (bind(t, V_TABLE, obj[V_TABLE], "table", 'f', 8, rows * t->width) < 0 ||
        bind(t, V_WRITTEN, obj[V_WRITTEN], "written", 'b', 1, state_rows) < 0 ||
        bind(t, V_DIRTY, obj[V_DIRTY], "dirty", 'i', 8, state_rows) < 0 ||
        bind(t, V_E, obj[V_E], "e", 'f', 8, N) < 0 || bind(t, V_EPOCH, obj[V_EPOCH], "epoch", 'i', 8, N) < 0 ||
        bind(t, V_W, obj[V_W], "w", 'f', 8, N) < 0 || bind(t, V_POWERS, obj[V_POWERS], "powers", 'f', 8, L) < 0 ||
        bind(t, V_PREFIX, obj[V_PREFIX], "prefix", 'u', 8, N) < 0 ||
        bind(t, V_OBS, obj[V_OBS], "obs", 'i', 8, N) < 0 ||
        bind(t, V_ACTIONS, obj[V_ACTIONS], "actions", 'i', 8, N) < 0 ||
        bind(t, V_PI, obj[V_PI], "pi", 'f', 8, N * n_act) < 0 ||
        bind(t, V_LAST_GRAD, obj[V_LAST_GRAD], "last_grad", 'f', 8, N * n_act) < 0) {
        tabular_release(t);
        return -1;
    }
    const uint8_t *written = BUF(t, V_WRITTEN, uint8_t);
    int64_t *dirty = BUF(t, V_DIRTY, int64_t);
    for (Py_ssize_t r = 0; r < state_rows; r++)
        if (written[r])
            dirty[t->n_dirty++] = r;
    t->ready = 1;
    return 0;
}

/* ------------------------------------------------------------------ OLPOMDP epochs */

/* theta0 <- theta0 + alpha (E A - B) in a row, with E of its agent. */
static inline void fold_row(const Tabular *t, double *row, double e)
{
    const Py_ssize_t n = t->n_act;
    for (Py_ssize_t a = 0; a < n; a++)
        row[a] += t->alpha * (e * row[n + a] - row[2 * n + a]);
}

/* A new epoch for agent i at `tick` that keeps its trace: fold, A <- w A, B <- 0, E <- 0. */
static void renew(Tabular *t, Py_ssize_t i, int64_t tick, double w)
{
    double *table = BUF(t, V_TABLE, double), *e = BUF(t, V_E, double);
    const uint8_t *written = BUF(t, V_WRITTEN, uint8_t);
    const Py_ssize_t n = t->n_act;
    for (Py_ssize_t s = 0; s < t->n_obs; s++) {
        Py_ssize_t r = i * t->n_obs + s;
        if (!written[r])
            continue;
        double *row = table + r * t->width;
        fold_row(t, row, e[i]);
        for (Py_ssize_t a = 0; a < n; a++) {
            row[n + a] *= w;
            row[2 * n + a] = 0.0;
        }
    }
    e[i] = 0.0;
    BUF(t, V_EPOCH, int64_t)[i] = tick;
    BUF(t, V_W, double)[i] = 1.0;
}

/* ------------------------------------------------------------------ the loop */

static void draw(Tabular *t, int64_t tick);

PyDoc_STRVAR(act_doc, "act(observations, tick)\n--\n\n"
                      "Draw every agent's action into the bound `actions` array (and `pi`, `obs`); "
                      "observations (N,) int64 in 0..n_obs-1, refused before anything changes.");

static PyObject *tabular_act(Tabular *t, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t tick;
    if (igrl_ready(t->ready) < 0 || igrl_nargs(nargs, 2, "act(observations, tick)") < 0
        || igrl_int64(args[1], &tick) < 0)
        return NULL;
    Py_buffer vo;
    if (igrl_get_view(args[0], &vo, "observations", 'i', 8, t->N, 0) < 0)
        return NULL;
    const int64_t *in = vo.buf;
    for (Py_ssize_t i = 0; i < t->N; i++)
        if ((uint64_t)in[i] >= (uint64_t)t->n_obs) {
            PyBuffer_Release(&vo);
            PyErr_Format(PyExc_ValueError, "observations must lie in 0..%zd", t->n_obs - 1);
            return NULL;
        }
    memcpy(BUF(t, V_OBS, int64_t), in, (size_t)t->N * 8);
    PyBuffer_Release(&vo);
    draw(t, tick);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(act_raw_doc, "act_raw(raw, tick, reduced_of_raw, turns_of_raw, out)\n--\n\n"
                          "act() on raw observations (N,) int64 in 0..len(reduced_of_raw)-1: each is "
                          "reduced by the tables (agent_worker.symmetry), the action drawn in the turned "
                          "frame (kept in `actions` for observe), and `out` (N,) int64 gets it turned back, "
                          "(a' + k) mod n_actions.");

static PyObject *tabular_act_raw(Tabular *t, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t tick;
    if (igrl_ready(t->ready) < 0
        || igrl_nargs(nargs, 5, "act_raw(raw, tick, reduced_of_raw, turns_of_raw, out)") < 0
        || igrl_int64(args[1], &tick) < 0)
        return NULL;
    Py_ssize_t n_raw = PyObject_Length(args[2]);
    if (n_raw < 0)
        return NULL;
    Py_buffer vo, vr, vk, vw;
    if (igrl_get_view(args[0], &vo, "raw", 'i', 8, t->N, 0) < 0)
        return NULL;
    if (igrl_get_view(args[2], &vr, "reduced_of_raw", 'i', 8, n_raw, 0) < 0) {
        PyBuffer_Release(&vo);
        return NULL;
    }
    if (igrl_get_view(args[3], &vk, "turns_of_raw", 'i', 8, n_raw, 0) < 0) {
        PyBuffer_Release(&vo);
        PyBuffer_Release(&vr);
        return NULL;
    }
    if (igrl_get_view(args[4], &vw, "out", 'i', 8, t->N, 1) < 0) {
        PyBuffer_Release(&vo);
        PyBuffer_Release(&vr);
        PyBuffer_Release(&vk);
        return NULL;
    }
    PyObject *result = NULL;
    const int64_t *raw = vo.buf, *reduced = vr.buf, *turns = vk.buf;
    int64_t *obs = BUF(t, V_OBS, int64_t), *actions = BUF(t, V_ACTIONS, int64_t), *out = vw.buf;
    for (Py_ssize_t i = 0; i < t->N; i++)
        if ((uint64_t)raw[i] >= (uint64_t)n_raw || (uint64_t)reduced[raw[i]] >= (uint64_t)t->n_obs) {
            PyErr_Format(PyExc_ValueError, "raw observations must lie in 0..%zd", n_raw - 1);
            goto done;
        }
    for (Py_ssize_t i = 0; i < t->N; i++)
        obs[i] = reduced[raw[i]];
    draw(t, tick);
    for (Py_ssize_t i = 0; i < t->N; i++)
        out[i] = (actions[i] + turns[raw[i]]) % t->n_act;
    result = Py_None;
    Py_INCREF(result);
done:
    PyBuffer_Release(&vo);
    PyBuffer_Release(&vr);
    PyBuffer_Release(&vk);
    PyBuffer_Release(&vw);
    return result;
}

/* Draw every agent's action for the observations in the bound `obs`. */
static void draw(Tabular *t, int64_t tick)
{
    const int64_t *obs = BUF(t, V_OBS, int64_t);
    int64_t *actions = BUF(t, V_ACTIONS, int64_t);
    double *table = BUF(t, V_TABLE, double), *pi = BUF(t, V_PI, double), *w = BUF(t, V_W, double);
    const double *e = BUF(t, V_E, double), *powers = BUF(t, V_POWERS, double);
    const int64_t *epoch = BUF(t, V_EPOCH, int64_t);
    const uint64_t *prefix = BUF(t, V_PREFIX, uint64_t);
    const Py_ssize_t n = t->n_act;
    const int learning = t->mode == OLPOMDP && t->beta > 0.0;
    double pref[MAX_ACTIONS];
    const Py_ssize_t ahead = 8; /* rows are random in tables of megabytes: ask for them early */
    if (t->mode != UNIFORM)
        for (Py_ssize_t i = 0; i < ahead && i < t->N; i++)
            IGRL_PREFETCH(table + (i * t->n_obs + obs[i]) * t->width);
    for (Py_ssize_t i = 0; i < t->N; i++) {
        double *p = pi + i * n;
        if (t->mode != UNIFORM && i + ahead < t->N) {
            const double *next = table + ((i + ahead) * t->n_obs + obs[i + ahead]) * t->width;
            IGRL_PREFETCH(next);
            IGRL_PREFETCH(next + 8);
        }
        if (t->mode == UNIFORM) {
            for (Py_ssize_t a = 0; a < n; a++)
                p[a] = 1.0 / (double)n;
        } else {
            if (learning) {
                int64_t age = tick - epoch[i];
                Py_ssize_t k = age < t->L - 1 ? (Py_ssize_t)age : t->L - 1;
                w[i] = powers[k < 0 ? 0 : k];
                if (fabs(e[i]) > CANCELLATION_BOUND * w[i] || age >= t->L - 1)
                    renew(t, i, tick, w[i]);
            }
            const double *row = table + (i * t->n_obs + obs[i]) * t->width;
            for (Py_ssize_t a = 0; a < n; a++)
                pref[a] = learning ? row[a] + t->alpha * (e[i] * row[n + a] - row[2 * n + a])
                          : t->mode == OLPOMDP ? row[a] : row[a] * t->scale;
            double top = pref[0], sum;
            for (Py_ssize_t a = 1; a < n; a++)
                top = pref[a] > top ? pref[a] : top;
            for (Py_ssize_t a = 0; a < n; a++)
                p[a] = exp(pref[a] - top);
            sum = p[0];
            for (Py_ssize_t a = 1; a < n; a++)
                sum += p[a];
            for (Py_ssize_t a = 0; a < n; a++)
                p[a] = p[a] / sum;
        }
        /* Inverse CDF: the first action whose cumulative probability exceeds u. */
        double u = igrl_uniform(igrl_extend(prefix[i], (uint64_t)tick)), cdf = p[0];
        int64_t action = cdf <= u;
        for (Py_ssize_t a = 1; a < n - 1; a++) {
            cdf += p[a];
            action += cdf <= u;
        }
        actions[i] = action;
    }
}

PyDoc_STRVAR(observe_doc, "observe(rewards)\n--\n\n"
                          "r_{t+1} of every agent (N,) float64: OLPOMDP's trace and parameter update for the "
                          "actions of the last act(); frozen and uniform tables do not learn.");

static PyObject *tabular_observe(Tabular *t, PyObject *arg)
{
    if (igrl_ready(t->ready) < 0)
        return NULL;
    if (t->mode != OLPOMDP)
        Py_RETURN_NONE;
    Py_buffer vr;
    if (igrl_get_view(arg, &vr, "rewards", 'f', 8, t->N, 0) < 0)
        return NULL;
    const double *rewards = vr.buf;
    double *table = BUF(t, V_TABLE, double), *e = BUF(t, V_E, double), *grad = BUF(t, V_LAST_GRAD, double);
    const double *pi = BUF(t, V_PI, double), *w = BUF(t, V_W, double);
    const int64_t *obs = BUF(t, V_OBS, int64_t), *actions = BUF(t, V_ACTIONS, int64_t);
    uint8_t *written = BUF(t, V_WRITTEN, uint8_t);
    int64_t *dirty = BUF(t, V_DIRTY, int64_t);
    const Py_ssize_t n = t->n_act;
    for (Py_ssize_t i = 0; i < t->N; i++) {
        Py_ssize_t r = i * t->n_obs + obs[i];
        double *row = table + r * t->width, *g = grad + i * n;
        for (Py_ssize_t a = 0; a < n; a++)
            g[a] = (double)(a == actions[i]) - pi[i * n + a];
        if (t->beta == 0.0) {
            double step = t->alpha * rewards[i];
            for (Py_ssize_t a = 0; a < n; a++)
                row[a] += step * g[a];
            continue;
        }
        for (Py_ssize_t a = 0; a < n; a++) {
            double scaled = g[a] / w[i];
            row[n + a] += scaled;
            row[2 * n + a] += scaled * e[i];
        }
        if (!written[r]) {
            written[r] = 1;
            dirty[t->n_dirty++] = r;
        }
        e[i] += rewards[i] * w[i];
    }
    PyBuffer_Release(&vr);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(begin_try_doc, "begin_try(tick)\n--\n\n"
                            "A try starts: fold every written row into theta0 and zero the trace (z = 0).");

static PyObject *tabular_begin_try(Tabular *t, PyObject *arg)
{
    int64_t tick;
    if (igrl_ready(t->ready) < 0 || igrl_int64(arg, &tick) < 0)
        return NULL;
    if (t->mode != OLPOMDP)
        Py_RETURN_NONE;
    double *table = BUF(t, V_TABLE, double), *e = BUF(t, V_E, double);
    uint8_t *written = BUF(t, V_WRITTEN, uint8_t);
    const int64_t *dirty = BUF(t, V_DIRTY, int64_t);
    const Py_ssize_t n = t->n_act;
    if (t->beta > 0.0) {
        for (Py_ssize_t d = 0; d < t->n_dirty; d++) {
            Py_ssize_t r = dirty[d];
            double *row = table + r * t->width;
            fold_row(t, row, e[r / t->n_obs]);
            for (Py_ssize_t a = 0; a < n; a++)
                row[n + a] = row[2 * n + a] = 0.0;
            written[r] = 0;
        }
        t->n_dirty = 0;
        for (Py_ssize_t i = 0; i < t->N; i++)
            e[i] = 0.0;
    }
    int64_t *epoch = BUF(t, V_EPOCH, int64_t);
    for (Py_ssize_t i = 0; i < t->N; i++)
        epoch[i] = tick;
    memset(BUF(t, V_LAST_GRAD, double), 0, (size_t)(t->N * n) * sizeof(double));
    Py_RETURN_NONE;
}

static PyMethodDef tabular_methods[] = {
    {"act", (PyCFunction)(void (*)(void))tabular_act, METH_FASTCALL, act_doc},
    {"act_raw", (PyCFunction)(void (*)(void))tabular_act_raw, METH_FASTCALL, act_raw_doc},
    {"observe", (PyCFunction)tabular_observe, METH_O, observe_doc},
    {"begin_try", (PyCFunction)tabular_begin_try, METH_O, begin_try_doc},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject TabularType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "agent_worker._tabular.Tabular",
    .tp_basicsize = sizeof(Tabular),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "A tabular learner's state arrays, bound for the compiled act / observe / begin_try.",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)tabular_init,
    .tp_dealloc = (destructor)tabular_dealloc,
    .tp_methods = tabular_methods,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_tabular", "The compiled hot path of igrl's tabular learners.", -1, NULL,
};

PyMODINIT_FUNC PyInit__tabular(void)
{
    if (PyType_Ready(&TabularType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&TabularType);
    if (PyModule_AddObject(m, "Tabular", (PyObject *)&TabularType) < 0 ||
        PyModule_AddIntConstant(m, "FROZEN", FROZEN) < 0 || PyModule_AddIntConstant(m, "OLPOMDP", OLPOMDP) < 0 ||
        PyModule_AddIntConstant(m, "UNIFORM", UNIFORM) < 0) {
        Py_DECREF(&TabularType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
