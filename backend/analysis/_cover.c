/* The Karp-Miller coverability tree in C, loaded through ctypes (cover_native.py).
 *
 * The construction of Cassandras and Lafortune (1999, sec. 4.4), after Karp
 * and Miller (1969), with the capacity and inhibitor extensions of
 * coverability.py, whose Python loop is the reference: this kernel builds
 * the same tree node for node (ids, markings, parents, transitions, classes,
 * the max_nodes stop).
 *
 * - Nodes are expanded breadth-first, which is creation order: a node is
 *   queued exactly when it is created as non-duplicate, so the queue is the
 *   non-duplicate nodes in increasing id.
 * - A successor x' = x + C e_t keeps omega where x has it; the omega rule
 *   compares the *unraised* x' with every ancestor y (x included, following
 *   parent pointers): when x' >= y, x' == y on the exact places (capacities,
 *   inhibitors) and x' != y, every place where x' > y becomes omega.
 * - x' is a duplicate when an earlier node has its marking: a hash set over
 *   the distinct markings.
 * - The enabled transitions of a node: on a small net every transition is
 *   tested, on a large one only the candidates (see enabled_set), so a node
 *   costs O(the arcs of its marked places), not O(transitions).
 *
 * Memory. A duplicate has the marking of the node it duplicates, so only
 * the distinct markings are stored, each as its non-zero entries (place
 * int32, count int64, omega as a sentinel) in one arena: linear in the
 * distinct markings times their marked places, not in nodes x places.
 * Dense rows would cost n_places words per marking (a net of 10,000 places
 * and 100,000 markings: 8 GB); the sparse rows cost what the markings hold.
 * The omega rule and the duplicate test read a sparse row against the
 * successor, which sits in one dense scratch vector (the only O(places)
 * array) and is updated in place by C e_t and undone afterwards.
 * Per node: parent, transition, depth and marking index (int32) and the
 * class (one byte). The arrays grow by doubling; the caller copies them
 * into numpy (rtm_cover_copy) and frees them (rtm_cover_free).
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define OMEGA_VALUE ((int64_t)1 << 62) /* the sentinel of coverability._W */
enum { KIND_NEW = 0, KIND_DUPLICATE = 1, KIND_TERMINAL = 2 };
#define PROGRESS_EVERY 65536

/* The sparse net: CompiledNet's CSR arrays as they are (row t of a relation
 * is [ptr[t], ptr[t+1]) of idx/value), its m0 and the exact places. */
typedef struct {
    const int64_t *pre_ptr, *inh_ptr, *cap_ptr, *d_ptr; /* row pointers */
    const int32_t *pre_idx, *inh_idx, *cap_idx, *d_idx; /* places */
    const int64_t *pre_w, *inh_w, *cap_lim, *d_val;     /* weights, limits, changes */
    const uint8_t *exact; /* per place: compared by equality, never omega */
    const int64_t *m0;
    /* Candidates on large nets: the transitions each place is an input of
     * (CSC of pre) and those without inputs, both in increasing order. */
    const int64_t *cons_ptr;
    const int32_t *cons_t, *free_t;
    int64_t n_places, n_transitions, n_free;
    int64_t small_net; /* transitions up to which every one is tested per node */
} rtm_cover_net;

typedef void (*rtm_cover_progress)(int64_t built, int64_t waiting);

/* The tree under construction (and the result handed to the caller). */
typedef struct {
    int32_t *parent, *via, *depth, *mark;
    uint8_t *kind;
    int64_t n_nodes, node_room;
    /* Distinct markings: row r is entries [row_ptr[r], row_ptr[r+1]). */
    int64_t *row_ptr, *row_sum;
    int32_t *row_first, *row_omegas;
    uint64_t *row_hash;
    int64_t n_rows, row_room;
    int32_t *e_idx;
    int64_t *e_val;
    int64_t n_entries, entry_room;
    int32_t *table; /* row index + 1, 0 = empty; open addressing */
    int64_t table_size;
    int64_t complete;
} rtm_cover_tree;

/* murmur3's 64-bit finaliser, per entry; entries are summed, so the hash of
 * a marking does not depend on the order its places are listed in. */
static inline uint64_t entry_hash(int64_t p, int64_t v) {
    uint64_t x = ((uint64_t)p * 0x9E3779B97F4A7C15ULL) ^ (uint64_t)v;
    x ^= x >> 33;
    x *= 0xFF51AFD7ED558CCDULL;
    x ^= x >> 33;
    x *= 0xC4CEB9FE1A85EC53ULL;
    x ^= x >> 33;
    return x;
}

static int grow(void **a, int64_t n, size_t item) {
    void *b = realloc(*a, (size_t)n * item);
    if (!b) return 0;
    *a = b;
    return 1;
}

static int grow_nodes(rtm_cover_tree *t) {
    const int64_t n = t->node_room * 2;
    if (!grow((void **)&t->parent, n, 4) || !grow((void **)&t->via, n, 4) ||
        !grow((void **)&t->depth, n, 4) || !grow((void **)&t->mark, n, 4) ||
        !grow((void **)&t->kind, n, 1))
        return 0;
    t->node_room = n;
    return 1;
}

static void table_insert(int32_t *table, int64_t size, uint64_t h, int32_t row) {
    uint64_t mask = (uint64_t)size - 1, i = h & mask;
    while (table[i]) i = (i + 1) & mask;
    table[i] = row + 1;
}

/* Append the successor in m (its non-zero places in supp) as a new distinct
 * row; 0 when out of memory. */
static int add_row(rtm_cover_tree *t, const int64_t *m, const int32_t *supp, int64_t n_supp,
                   uint64_t h, int64_t sum, int32_t omegas, int32_t first_node) {
    if (t->n_rows + 2 > t->row_room) {
        const int64_t n = t->row_room * 2;
        if (!grow((void **)&t->row_ptr, n + 1, 8) || !grow((void **)&t->row_sum, n, 8) ||
            !grow((void **)&t->row_first, n, 4) || !grow((void **)&t->row_omegas, n, 4) ||
            !grow((void **)&t->row_hash, n, 8))
            return 0;
        t->row_room = n;
    }
    while (t->n_entries + n_supp > t->entry_room) {
        const int64_t n = t->entry_room * 2;
        if (!grow((void **)&t->e_idx, n, 4) || !grow((void **)&t->e_val, n, 8)) return 0;
        t->entry_room = n;
    }
    if (2 * (t->n_rows + 1) > t->table_size) { /* keep the load at most 1/2 */
        const int64_t size = t->table_size * 2;
        int32_t *table = calloc((size_t)size, sizeof(int32_t));
        if (!table) return 0;
        for (int64_t r = 0; r < t->n_rows; r++)
            table_insert(table, size, t->row_hash[r], (int32_t)r);
        free(t->table);
        t->table = table, t->table_size = size;
    }
    const int64_t r = t->n_rows, at = t->n_entries;
    for (int64_t i = 0; i < n_supp; i++) t->e_idx[at + i] = supp[i], t->e_val[at + i] = m[supp[i]];
    t->n_entries += n_supp;
    t->row_ptr[r + 1] = t->n_entries;
    t->row_sum[r] = sum, t->row_omegas[r] = omegas, t->row_first[r] = first_node;
    t->row_hash[r] = h;
    table_insert(t->table, t->table_size, h, (int32_t)r);
    t->n_rows++;
    return 1;
}

/* The row holding the marking in m (n_supp non-zero places, hash h), or -1. */
static int64_t find_row(const rtm_cover_tree *t, const int64_t *m, int64_t n_supp, uint64_t h) {
    uint64_t mask = (uint64_t)t->table_size - 1, i = h & mask;
    for (; t->table[i]; i = (i + 1) & mask) {
        const int64_t r = t->table[i] - 1;
        if (t->row_hash[r] != h) continue;
        const int64_t a = t->row_ptr[r], b = t->row_ptr[r + 1];
        if (b - a != n_supp) continue;
        int64_t e = a;
        while (e < b && m[t->e_idx[e]] == t->e_val[e]) e++;
        if (e == b) return r; /* same support size, every stored entry equal */
    }
    return -1;
}

static int enabled(const rtm_cover_net *net, const int64_t *m, int64_t t) {
    for (int64_t a = net->pre_ptr[t]; a < net->pre_ptr[t + 1]; a++)
        if (m[net->pre_idx[a]] < net->pre_w[a]) return 0;
    for (int64_t a = net->inh_ptr[t]; a < net->inh_ptr[t + 1]; a++)
        if (m[net->inh_idx[a]] >= net->inh_w[a]) return 0;
    for (int64_t a = net->cap_ptr[t]; a < net->cap_ptr[t + 1]; a++)
        if (m[net->cap_idx[a]] > net->cap_lim[a]) return 0;
    return 1;
}

static int by_index(const void *a, const void *b) {
    const int32_t x = *(const int32_t *)a, y = *(const int32_t *)b;
    return (x > y) - (x < y);
}

/* The transitions enabled at m (marked places supp), in increasing index
 * into out; returns how many. On a large net only the candidates are
 * tested: a transition with an input arc is enabled only if that input is
 * marked, so the consumers of the marked places plus the transitions
 * without inputs hold every enabled one (as in LoLA's and verifypn's
 * successor generators). seen is a per-transition scratch, left zero. */
static int64_t enabled_set(const rtm_cover_net *net, const int64_t *m, const int32_t *supp,
                           int64_t n_supp, int32_t *out, uint8_t *seen) {
    int64_t n = 0;
    if (net->n_transitions <= net->small_net) {
        for (int64_t t = 0; t < net->n_transitions; t++)
            if (enabled(net, m, t)) out[n++] = (int32_t)t;
        return n;
    }
    for (int64_t i = 0; i < net->n_free; i++) out[n++] = net->free_t[i], seen[net->free_t[i]] = 1;
    for (int64_t i = 0; i < n_supp; i++) {
        const int32_t p = supp[i];
        for (int64_t a = net->cons_ptr[p]; a < net->cons_ptr[p + 1]; a++) {
            const int32_t t = net->cons_t[a];
            if (!seen[t]) seen[t] = 1, out[n++] = t;
        }
    }
    int64_t k = 0;
    for (int64_t i = 0; i < n; i++) {
        seen[out[i]] = 0;
        if (enabled(net, m, out[i])) out[k++] = out[i];
    }
    qsort(out, (size_t)k, sizeof(int32_t), by_index);
    return k;
}

/* Scratch of one construction: the dense current marking and its support. */
typedef struct {
    int64_t *m;          /* the node being expanded, then each successor in turn */
    uint8_t *in_supp;    /* places marked in the node being expanded */
    int32_t *supp;       /* the node's marked places */
    int32_t *succ;       /* the successor's marked places */
    int32_t *raise;      /* places the omega rule raises */
    int64_t *saved;      /* their values before raising */
    uint64_t *stamp;     /* ancestor support marks, compared with tick */
    uint8_t *raised;     /* places already in raise */
    int32_t *enabled;    /* the enabled transitions of the node */
    uint8_t *seen;       /* candidate transitions already listed */
    uint64_t tick;
} scratch;

static void load_row(const rtm_cover_tree *t, scratch *s, int64_t r, int64_t *n_supp) {
    const int64_t a = t->row_ptr[r], b = t->row_ptr[r + 1];
    for (int64_t e = a; e < b; e++) {
        const int32_t p = t->e_idx[e];
        s->m[p] = t->e_val[e], s->in_supp[p] = 1, s->supp[e - a] = p;
    }
    *n_supp = b - a;
}

static void unload_row(scratch *s, int64_t n_supp) {
    for (int64_t i = 0; i < n_supp; i++) s->m[s->supp[i]] = 0, s->in_supp[s->supp[i]] = 0;
}

/* The omega rule for the successor in s->m (support s->succ, n places):
 * collects in s->raise the places where it exceeds an ancestor of node x
 * that it strictly covers with equality on the exact places. Returns how
 * many; the successor is not changed. */
static int64_t omega_rule(const rtm_cover_net *net, const rtm_cover_tree *t, scratch *s, int64_t x,
                          int64_t n, int64_t sum, int32_t omegas) {
    const int64_t *m = s->m;
    int64_t n_raise = 0;
    for (int64_t y = x; y >= 0; y = t->parent[y]) {
        const int64_t r = t->mark[y], a = t->row_ptr[r], b = t->row_ptr[r + 1];
        /* Necessary for x' >= y: supp(y) within supp(x'), omega(y) within
         * omega(x'), and equal omega sets give finite sums in order. */
        if (b - a > n || t->row_omegas[r] > omegas) continue;
        if (t->row_omegas[r] == omegas && t->row_sum[r] > sum) continue;
        int strict = 0, covers = 1;
        for (int64_t e = a; e < b && covers; e++) {
            const int32_t p = t->e_idx[e];
            const int64_t v = t->e_val[e], w = m[p];
            if (w < v || (w != v && net->exact[p])) covers = 0;
            else if (w > v) strict = 1;
        }
        if (!covers) continue;
        const int outside = n > b - a; /* x' marks places y leaves empty */
        if (outside) {
            const uint64_t tick = ++s->tick;
            for (int64_t e = a; e < b; e++) s->stamp[t->e_idx[e]] = tick;
            for (int64_t i = 0; i < n && covers; i++)
                if (s->stamp[s->succ[i]] != tick && net->exact[s->succ[i]]) covers = 0;
            if (!covers) continue;
            for (int64_t i = 0; i < n; i++) {
                const int32_t p = s->succ[i];
                if (s->stamp[p] != tick && m[p] != OMEGA_VALUE && !s->raised[p])
                    s->raised[p] = 1, s->raise[n_raise++] = p;
            }
        } else if (!strict) {
            continue; /* x' == y */
        }
        for (int64_t e = a; e < b; e++) {
            const int32_t p = t->e_idx[e];
            if (m[p] > t->e_val[e] && m[p] != OMEGA_VALUE && !s->raised[p])
                s->raised[p] = 1, s->raise[n_raise++] = p;
        }
    }
    return n_raise;
}

static void free_tree_arrays(rtm_cover_tree *t) {
    free(t->parent), free(t->via), free(t->depth), free(t->mark), free(t->kind);
    free(t->row_ptr), free(t->row_sum), free(t->row_first), free(t->row_omegas);
    free(t->row_hash), free(t->e_idx), free(t->e_val), free(t->table);
}

void rtm_cover_free(rtm_cover_tree *t) {
    if (!t) return;
    free_tree_arrays(t);
    free(t);
}

static void free_scratch(scratch *s) {
    free(s->m), free(s->in_supp), free(s->supp), free(s->succ), free(s->raise);
    free(s->saved), free(s->stamp), free(s->raised), free(s->enabled), free(s->seen);
}

/* Build the tree of net from m0, at most max_nodes nodes (1 <= max_nodes
 * < 2^31). Returns the tree, or NULL when memory ran out. */
rtm_cover_tree *rtm_cover_build(const rtm_cover_net *net, int64_t max_nodes,
                                rtm_cover_progress progress) {
    const int64_t P = net->n_places, T = net->n_transitions;
    rtm_cover_tree *t = calloc(1, sizeof(rtm_cover_tree));
    scratch s = {0};
    if (!t) return NULL;
    const size_t np = (size_t)P + 1;
    s.m = calloc(np, 8), s.in_supp = calloc(np, 1), s.supp = malloc(np * 4);
    s.succ = malloc(np * 4), s.raise = malloc(np * 4), s.saved = malloc(np * 8);
    s.stamp = calloc(np, 8), s.raised = calloc(np, 1), s.enabled = malloc(((size_t)T + 1) * 4);
    s.seen = calloc((size_t)T + 1, 1);
    t->node_room = 1024, t->row_room = 1024, t->entry_room = 4096, t->table_size = 4096;
    t->parent = malloc(4 * 1024), t->via = malloc(4 * 1024), t->depth = malloc(4 * 1024);
    t->mark = malloc(4 * 1024), t->kind = malloc(1024);
    t->row_ptr = malloc(8 * 1025), t->row_sum = malloc(8 * 1024), t->row_hash = malloc(8 * 1024);
    t->row_first = malloc(4 * 1024), t->row_omegas = malloc(4 * 1024);
    t->e_idx = malloc(4 * 4096), t->e_val = malloc(8 * 4096), t->table = calloc(4096, 4);
    if (!s.m || !s.in_supp || !s.supp || !s.succ || !s.raise || !s.saved || !s.stamp ||
        !s.raised || !s.enabled || !s.seen || !t->parent || !t->via || !t->depth ||
        !t->mark || !t->kind || !t->row_ptr || !t->row_sum || !t->row_hash ||
        !t->row_first || !t->row_omegas || !t->e_idx || !t->e_val || !t->table)
        goto no_memory;

    /* The root. */
    int64_t n_supp = 0, sum = 0;
    uint64_t h = 0;
    for (int64_t p = 0; p < P; p++)
        if (net->m0[p]) {
            s.m[p] = net->m0[p], s.supp[n_supp++] = (int32_t)p;
            sum += net->m0[p], h += entry_hash(p, net->m0[p]);
        }
    t->row_ptr[0] = 0;
    if (!add_row(t, s.m, s.supp, n_supp, h, sum, 0, 0)) goto no_memory;
    for (int64_t i = 0; i < n_supp; i++) s.m[s.supp[i]] = 0;
    t->parent[0] = -1, t->via[0] = -1, t->depth[0] = 0, t->mark[0] = 0, t->kind[0] = KIND_NEW;
    t->n_nodes = 1;
    t->complete = 1;
    int64_t waiting = 1, next_report = PROGRESS_EVERY, x = 0;

    for (; x < t->n_nodes && t->complete; x++) {
        if (t->kind[x] == KIND_DUPLICATE) continue;
        waiting--;
        load_row(t, &s, t->mark[x], &n_supp);
        const int64_t n_en = enabled_set(net, s.m, s.supp, n_supp, s.enabled, s.seen);
        if (n_en == 0) t->kind[x] = KIND_TERMINAL;
        const int64_t r_x = t->mark[x];
        const int32_t omegas_x = t->row_omegas[r_x];
        for (int64_t k = 0; k < n_en; k++) {
            if (t->n_nodes >= max_nodes) {
                t->complete = 0;
                break;
            }
            const int64_t tr = s.enabled[k];
            const int64_t a = net->d_ptr[tr], b = net->d_ptr[tr + 1];
            /* x' = x + C e_t in place (omega stays omega). */
            for (int64_t e = a; e < b; e++) {
                const int32_t p = net->d_idx[e];
                if (s.m[p] != OMEGA_VALUE) s.m[p] += net->d_val[e];
            }
            int64_t n = 0, sum_x = 0;
            for (int64_t i = 0; i < n_supp; i++)
                if (s.m[s.supp[i]]) s.succ[n++] = s.supp[i];
            for (int64_t e = a; e < b; e++) {
                const int32_t p = net->d_idx[e];
                if (!s.in_supp[p] && s.m[p]) s.succ[n++] = p;
            }
            for (int64_t i = 0; i < n; i++)
                if (s.m[s.succ[i]] != OMEGA_VALUE) sum_x += s.m[s.succ[i]];
            int64_t n_raise = omega_rule(net, t, &s, x, n, sum_x, omegas_x);
            for (int64_t i = 0; i < n_raise; i++) {
                const int32_t p = s.raise[i];
                s.saved[i] = s.m[p], sum_x -= s.m[p], s.m[p] = OMEGA_VALUE, s.raised[p] = 0;
            }
            h = 0;
            for (int64_t i = 0; i < n; i++) h += entry_hash(s.succ[i], s.m[s.succ[i]]);

            if (t->n_nodes == t->node_room && !grow_nodes(t)) goto no_memory;
            const int64_t c = t->n_nodes++;
            t->parent[c] = (int32_t)x, t->via[c] = (int32_t)tr, t->depth[c] = t->depth[x] + 1;
            int64_t r = find_row(t, s.m, n, h);
            if (r < 0) {
                r = t->n_rows;
                if (!add_row(t, s.m, s.succ, n, h, sum_x, omegas_x + (int32_t)n_raise, (int32_t)c))
                    goto no_memory;
                t->kind[c] = KIND_NEW;
                waiting++;
            } else {
                t->kind[c] = KIND_DUPLICATE;
            }
            t->mark[c] = (int32_t)r;

            /* Back to x: undo the omegas, then the firing; the places that
             * x left empty are zero again. */
            for (int64_t i = n_raise - 1; i >= 0; i--) s.m[s.raise[i]] = s.saved[i];
            for (int64_t e = a; e < b; e++) {
                const int32_t p = net->d_idx[e];
                if (s.m[p] != OMEGA_VALUE) s.m[p] -= net->d_val[e];
            }
        }
        unload_row(&s, n_supp);
        if (progress && t->n_nodes >= next_report) {
            progress(t->n_nodes, waiting);
            next_report = t->n_nodes + PROGRESS_EVERY;
        }
    }
    /* Nodes left unexpanded by max_nodes still get their true class. */
    for (; x < t->n_nodes; x++) {
        if (t->kind[x] == KIND_DUPLICATE) continue;
        load_row(t, &s, t->mark[x], &n_supp);
        if (!enabled_set(net, s.m, s.supp, n_supp, s.enabled, s.seen)) t->kind[x] = KIND_TERMINAL;
        unload_row(&s, n_supp);
    }
    if (progress) progress(t->n_nodes, t->complete ? 0 : waiting);
    free_scratch(&s);
    return t;

no_memory:
    free_scratch(&s);
    rtm_cover_free(t);
    return NULL;
}

/* Sizes of a built tree: nodes, distinct markings, stored entries, complete. */
void rtm_cover_sizes(const rtm_cover_tree *t, int64_t *out) {
    out[0] = t->n_nodes, out[1] = t->n_rows, out[2] = t->n_entries, out[3] = t->complete;
}

/* Copy a built tree into the caller's arrays (sized by rtm_cover_sizes). */
void rtm_cover_copy(const rtm_cover_tree *t, int32_t *parent, int32_t *via, int32_t *depth,
                    int32_t *mark, uint8_t *kind, int64_t *row_ptr, int32_t *row_first,
                    int32_t *e_idx, int64_t *e_val) {
    const size_t n = (size_t)t->n_nodes, r = (size_t)t->n_rows, e = (size_t)t->n_entries;
    memcpy(parent, t->parent, 4 * n), memcpy(via, t->via, 4 * n), memcpy(depth, t->depth, 4 * n);
    memcpy(mark, t->mark, 4 * n), memcpy(kind, t->kind, n);
    memcpy(row_ptr, t->row_ptr, 8 * (r + 1)), memcpy(row_first, t->row_first, 4 * r);
    memcpy(e_idx, t->e_idx, 4 * e), memcpy(e_val, t->e_val, 8 * e);
}
