/* Compiled kernels of the reachability analysis, in C, loaded through ctypes.
 *
 * rtm_bfs is the breadth-first search of explore_numba.bfs (the numba
 * kernel, kept as the fallback when this library is not built): the same
 * states, edges, exit codes and state numbering, so the Python driver
 * (explore_compiled.CompiledSearch) runs either. Unlike the numba kernel it
 * grows its buffers itself (rtm_reserve, in blocks this library maps) and
 * hands back only to widen the key layout, at the end, and to pause. It exists
 * because numba's start-up (import and loading cached machine code) costs a
 * process about a second, several times the whole search of a net with half
 * a million markings; a shared library loads in a millisecond.
 *
 * The other kernels read the graph the search leaves behind (edges sorted by
 * source, i.e. CSR): strongly connected components by an iterative Tarjan
 * (Tarjan 1972), the per-transition facts liveness needs (Murata 1989,
 * sec. IV-C) and the first state enabling each given pair of transitions.
 * No function keeps state between calls. The search's growing buffers are
 * this library's blocks, held by the caller between calls (rtm_buffers, freed
 * by rtm_release); every other array is the caller's (numpy), and scratch
 * space is allocated here and freed before returning.
 */
#define _GNU_SOURCE /* mremap (Linux) */
#include <stdint.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>

enum { DONE = 0, GROW = 1, WIDEN = 2, LIMIT = 3, NO_MEMORY = 4, PAUSE = 5 };
#define SMALL_NET 128 /* transitions up to which every one is tested per state */
#define TAG_MASK 0xFFFFFFFF00000000ULL
#define INDEX_MASK 0xFFFFFFFFULL

/* The same mix as explore_numba._hash (murmur3's finaliser per word). */
static inline uint64_t key_hash(const uint64_t *key, int64_t n_words) {
    uint64_t h = 0x9E3779B97F4A7C15ULL;
    for (int64_t w = 0; w < n_words; w++) {
        uint64_t x = key[w] ^ h;
        x ^= x >> 33;
        x *= 0xFF51AFD7ED558CCDULL;
        x ^= x >> 33;
        x *= 0xC4CEB9FE1A85EC53ULL;
        x ^= x >> 33;
        h = x;
    }
    return h;
}

/* A hash slot is one word, the state index + 1 (0 = empty) below the hash's
 * high half as a tag; a probe reads the key from keys[] only when the tags
 * agree (a slot holding the one-word key itself measured no faster). A
 * key's home slot is the top log2(table_size) bits of its hash, which lie in
 * the tag: a table grows by reinserting its own slots (rtm_reserve), never
 * reading a key, and in the order of the old table, so that its writes go
 * through the new table from front to back. Tables hold at most 2**32 slots
 * (a state index is 32 bits; the search stops before 2**31 states). */
static inline int table_shift(int64_t table_size) {
    return 64 - __builtin_ctzll((uint64_t)table_size);
}

void rtm_rebuild_table(const uint64_t *keys, int64_t n, int64_t n_words, uint64_t *table,
                       int64_t table_size) {
    const uint64_t mask = (uint64_t)table_size - 1;
    const int shift = table_shift(table_size);
    uint64_t hs[16];
    memset(table, 0, sizeof(uint64_t) * (size_t)table_size);
    for (int64_t s0 = 0; s0 < n; s0 += 16) {
        const int64_t end = s0 + 16 < n ? s0 + 16 : n;
        for (int64_t s = s0; s < end; s++) { /* hash a batch, prefetch its slots */
            hs[s - s0] = key_hash(keys + s * n_words, n_words);
            __builtin_prefetch(table + (hs[s - s0] >> shift), 1);
        }
        for (int64_t s = s0; s < end; s++) {
            const uint64_t hv = hs[s - s0];
            uint64_t h = hv >> shift;
            while (table[h] != 0) h = (h + 1) & mask;
            table[h] = (hv & TAG_MASK) | (uint64_t)(s + 1);
        }
    }
}

/* Arrays of the net and of the key layout, as CompiledSearch holds them. */
typedef struct {
    const int64_t *field_word, *field_max, *word_ptr, *word_places;
    const uint64_t *field_shift;
    const int64_t *pre_ptr, *pre_idx, *pre_w, *inh_ptr, *inh_idx, *inh_w;
    const int64_t *cap_ptr, *cap_idx, *cap_lim, *d_ptr, *d_idx, *d_val;
    const int64_t *dk_ptr, *dk_word;
    const uint64_t *dk_val;
    const int64_t *cons_ptr, *cons_t, *free_t;
    /* Mask tests (see explore_compiled._mask_tests): for a transition with
     * fast[t], t is enabled iff every word w of ft has (key[w] & mask) ==
     * val, and its firing overflows a field iff some word of fg has
     * key[w] & mask != 0 (then the general rule below decides). */
    const uint8_t *fast;
    const int64_t *ft_ptr, *ft_word, *fg_ptr, *fg_word;
    const uint64_t *ft_mask, *fg_mask, *ft_val;
    /* State-machine components (statespace_keys): field k, (key[comp_word[k]]
     * >> comp_shift[k]) & comp_mask[k], is the code i of the one marked
     * place comp_places[comp_ptr[k] + i]; word_places lists the other,
     * counted places only. */
    const int64_t *comp_ptr, *comp_places, *comp_word;
    const uint64_t *comp_shift, *comp_mask;
    int64_t n_free, n_places, n_transitions, n_words, decode_always, n_comp;
} rtm_net;

/* Search buffers; their sizes are the capacities the kernel must respect. */
typedef struct {
    uint64_t *keys, *table;
    int32_t *src, *dst;
    void *trans;
    int64_t *parent, *counters, *bounds, *need, *rowptr;
    int64_t key_rows, table_size, edge_room, trans_bytes, max_states, key_words;
    /* grows_here: the blocks are this library's (rtm_reserve), and the
     * search grows them itself instead of handing back GROW; it then hands
     * back PAUSE once pause_at states are found, for the caller's progress. */
    int64_t grows_here, pause_at;
} rtm_buffers;

/* The buffers that grow with the search (keys, parent, rowptr, dst, trans
 * and the table) in memory this library maps, for a caller that lets
 * rtm_reserve grow them: a block grows by remapping its pages (mremap: no
 * copy, and no page of the new room is touched until the search writes it),
 * where numpy arrays would be copied into larger ones, and the table is
 * rehashed from its own slots. Blocks are mapped here rather than malloc'd
 * because glibc raises its mmap threshold (up to 32 MiB) as large blocks are
 * freed, and a realloc below the threshold copies. Each block starts with a
 * header holding its mapped size, so a block that grew while another failed
 * to is still freed whole. src is never allocated here: such a caller keeps
 * rowptr instead. */
#define BLOCK_HEADER 64 /* keeps the data 64-byte aligned */
#ifdef __linux__
#include <sys/mman.h>
#include <unistd.h>

static int grow_block(void **block, size_t bytes) {
    const size_t page = (size_t)sysconf(_SC_PAGESIZE);
    const size_t size = (bytes + BLOCK_HEADER + page - 1) / page * page;
    char *base = *block ? (char *)*block - BLOCK_HEADER : NULL;
    void *p = base ? mremap(base, *(size_t *)base, size, MREMAP_MAYMOVE)
                   : mmap(NULL, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) return -1;
    *(size_t *)p = size;
    *block = (char *)p + BLOCK_HEADER;
    return 0;
}

static void free_block(void *block) {
    if (block) {
        char *base = (char *)block - BLOCK_HEADER;
        munmap(base, *(size_t *)base);
    }
}
#else
static int grow_block(void **block, size_t bytes) {
    char *base = *block ? (char *)*block - BLOCK_HEADER : NULL;
    char *p = realloc(base, bytes + BLOCK_HEADER);
    if (!p) return -1;
    *block = p + BLOCK_HEADER;
    return 0;
}

static void free_block(void *block) {
    if (block) free((char *)block - BLOCK_HEADER);
}
#endif

static int grow_table(rtm_buffers *buf, int64_t size) {
    if (size > (1LL << 32)) return -1;
    uint64_t *table = NULL;
    if (grow_block((void **)&table, sizeof(uint64_t) * (size_t)size)) return -1;
#ifndef __linux__
    memset(table, 0, sizeof(uint64_t) * (size_t)size); /* fresh mapped pages are zero */
#endif
    if (buf->table) {
        const uint64_t mask = (uint64_t)size - 1;
        const int shift = table_shift(size);
        for (int64_t i = 0; i < buf->table_size; i++) {
            const uint64_t r = buf->table[i];
            if (r == 0) continue;
            uint64_t h = r >> shift; /* the tag holds the top bits of the hash */
            while (table[h] != 0) h = (h + 1) & mask;
            table[h] = r;
        }
        free_block(buf->table);
    }
    buf->table = table, buf->table_size = size;
    return 0;
}

/* Room for key_rows states of n_words words, edge_room edges and a table of
 * table_size slots (a power of two); what is already larger is kept. A
 * change of n_words (the key layout widened) keeps the rows' room but not
 * their contents: the caller rewrites every key. Returns 0, or -1 when memory
 * cannot be had (the capacities are then those every block still has). */
int64_t rtm_reserve(rtm_buffers *buf, int64_t n_words, int64_t key_rows, int64_t edge_room,
                    int64_t table_size) {
    if (key_rows > buf->key_rows || n_words != buf->key_words) {
        const size_t rows = (size_t)(key_rows > buf->key_rows ? key_rows : buf->key_rows);
        if (grow_block((void **)&buf->parent, sizeof(int64_t) * rows) ||
            grow_block((void **)&buf->rowptr, sizeof(int64_t) * (rows + 1)) ||
            grow_block((void **)&buf->keys, sizeof(uint64_t) * rows * (size_t)n_words))
            return -1;
        buf->key_rows = (int64_t)rows, buf->key_words = n_words;
    }
    if (edge_room > buf->edge_room) {
        const size_t room = (size_t)edge_room;
        if (grow_block((void **)&buf->dst, sizeof(int32_t) * room) ||
            grow_block(&buf->trans, (size_t)buf->trans_bytes * room))
            return -1;
        buf->edge_room = edge_room;
    }
    if (table_size > buf->table_size && grow_table(buf, table_size)) return -1;
    return 0;
}

/* Room for the expansion of one more state of the search (at most n_t
 * successors): the sizes the Python driver's CompiledSearch._grow asks for. */
static int make_room(rtm_buffers *buf, int64_t n, int64_t n_edges, int64_t n_t) {
    const int64_t room = n + n_t + 16;
    int64_t edge_room = buf->edge_room, key_rows = buf->key_rows, slots = buf->table_size;
    if (n_edges + n_t + 1 > edge_room)
        edge_room = n_edges + n_t + 1 > 4 * edge_room ? n_edges + n_t + 1 : 4 * edge_room;
    if (room > key_rows) key_rows = room > 4 * key_rows ? room : 4 * key_rows;
    while (10 * room > 7 * slots) slots *= 2;
    return (int)rtm_reserve(buf, buf->key_words, key_rows, edge_room, slots);
}

/* The buffers cut to n states and n_edges edges; the table freed. A
 * shrinking remap that fails leaves its block as it was, larger. */
void rtm_shrink(rtm_buffers *buf, int64_t n, int64_t n_edges) {
    free_block(buf->table);
    buf->table = NULL, buf->table_size = 0;
    grow_block((void **)&buf->keys, sizeof(uint64_t) * (size_t)(n * buf->key_words));
    grow_block((void **)&buf->parent, sizeof(int64_t) * (size_t)n);
    grow_block((void **)&buf->rowptr, sizeof(int64_t) * (size_t)(n + 1));
    grow_block((void **)&buf->dst, sizeof(int32_t) * (size_t)n_edges);
    grow_block(&buf->trans, (size_t)(buf->trans_bytes * n_edges));
    buf->key_rows = n, buf->edge_room = n_edges;
}

void rtm_release(rtm_buffers *buf) {
    free_block(buf->keys), free_block(buf->table), free_block(buf->dst);
    free_block(buf->trans), free_block(buf->parent), free_block(buf->rowptr);
    buf->keys = NULL, buf->table = NULL, buf->dst = NULL, buf->trans = NULL;
    buf->parent = NULL, buf->rowptr = NULL;
}

/* The code of component k in the key ks: the position of its marked place. */
static inline int64_t comp_code(const rtm_net *net, const uint64_t *ks, int64_t k) {
    return (int64_t)((ks[net->comp_word[k]] >> net->comp_shift[k]) & net->comp_mask[k]);
}

/* The marked places of the state with key ks: m[p] set, their indices in
 * touched (zero words are skipped for the counted places: a component's
 * code 0 is a marked place); returns how many. */
static inline int64_t decode(const rtm_net *net, const uint64_t *ks, int64_t *m, int64_t *touched) {
    int64_t n_touched = 0;
    for (int64_t w = 0; w < net->n_words; w++) {
        const uint64_t x = ks[w];
        if (x == 0) continue;
        for (int64_t a = net->word_ptr[w]; a < net->word_ptr[w + 1]; a++) {
            const int64_t p = net->word_places[a];
            const int64_t v = (int64_t)((x >> net->field_shift[p]) & (uint64_t)net->field_max[p]);
            if (v) m[p] = v, touched[n_touched++] = p;
        }
    }
    for (int64_t k = 0; k < net->n_comp; k++) {
        const int64_t p = net->comp_places[net->comp_ptr[k] + comp_code(net, ks, k)];
        m[p] = 1, touched[n_touched++] = p;
    }
    return n_touched;
}

/* Place bounds and the largest token total over the states with keys
 * 0..n-1 (bounds start from the caller's values: m0). */
void rtm_bounds(const rtm_net *net, const uint64_t *keys, int64_t n, int64_t *bounds,
                int64_t *max_total) {
    /* One-bit fields: OR of all keys gives their bounds, a popcount their
     * tokens; wider fields are decoded. */
    /* A component holds one token in every state; which of its places
     * ever do is marked in held[]. */
    const int64_t n_words = net->n_words, n_comp = net->n_comp;
    uint64_t *one = calloc((size_t)n_words + 1, sizeof(uint64_t));
    uint64_t *seen = calloc((size_t)n_words + 1, sizeof(uint64_t));
    int64_t *wide = malloc(sizeof(int64_t) * ((size_t)net->n_places + 1));
    uint8_t *held = calloc((size_t)net->comp_ptr[n_comp] + 1, 1);
    int64_t n_wide = 0;
    if (!one || !seen || !wide || !held) {
        free(one), free(seen), free(wide), free(held);
        *max_total = -1;
        return;
    }
    for (int64_t w = 0; w < n_words; w++)
        for (int64_t a = net->word_ptr[w]; a < net->word_ptr[w + 1]; a++) {
            const int64_t p = net->word_places[a];
            if (net->field_max[p] == 1) one[w] |= 1ULL << net->field_shift[p];
            else wide[n_wide++] = p;
        }
    for (int64_t s = 0; s < n; s++) {
        const uint64_t *ks = keys + s * n_words;
        int64_t total = n_comp;
        for (int64_t k = 0; k < n_comp; k++) held[net->comp_ptr[k] + comp_code(net, ks, k)] = 1;
        for (int64_t w = 0; w < n_words; w++) {
            seen[w] |= ks[w];
            total += __builtin_popcountll(ks[w] & one[w]);
        }
        for (int64_t i = 0; i < n_wide; i++) {
            const int64_t p = wide[i];
            const uint64_t x = ks[net->field_word[p]];
            const int64_t v = (int64_t)((x >> net->field_shift[p]) & (uint64_t)net->field_max[p]);
            total += v;
            if (v > bounds[p]) bounds[p] = v;
        }
        if (total > *max_total) *max_total = total;
    }
    for (int64_t w = 0; w < n_words; w++)
        for (int64_t a = net->word_ptr[w]; a < net->word_ptr[w + 1]; a++) {
            const int64_t p = net->word_places[a];
            if (net->field_max[p] == 1 && (seen[w] >> net->field_shift[p]) & 1 && bounds[p] < 1)
                bounds[p] = 1;
        }
    for (int64_t a = 0; a < net->comp_ptr[n_comp]; a++)
        if (held[a] && bounds[net->comp_places[a]] < 1) bounds[net->comp_places[a]] = 1;
    free(one), free(seen), free(wide), free(held);
}

#define BATCH 16 /* successors looked up together */

/* The first word test of a transition (a small net's prefilter): t can be
 * enabled only if (key[word] & mask) == value. A transition without mask
 * tests has mask 0 and value 0, so it always passes to the full test. */
typedef struct {
    int64_t word;
    uint64_t mask, value;
} first_test;

/* What lookup_batch updates: the state and edge counts, and whether the
 * state limit refused a new state. */
typedef struct {
    uint64_t *keys, *table;
    rtm_buffers *buf;
    int64_t n, n_edges, n_words, truncated;
    uint64_t mask;
    int shift;
} search_state;

/* Look up (and insert, in order) nb successors of state s: first read each
 * one's slot and prefetch the stored key its tag points to, then probe. The
 * order of insertion is the order of the transitions, so states are
 * numbered as by one probe after the other. */
static inline void lookup_batch(search_state *st, const uint64_t *batch, const uint64_t *bhash,
                                const int64_t *btrans, int64_t nb, int64_t s) {
    const int64_t n_words = st->n_words;
    const uint64_t mask = st->mask;
    const int shift = st->shift;
    uint64_t *keys = st->keys, *table = st->table;
    rtm_buffers *buf = st->buf;
    for (int64_t b = 0; b < nb; b++) {
        const uint64_t r = table[bhash[b] >> shift];
        if (r != 0 && (r & TAG_MASK) == (bhash[b] & TAG_MASK))
            __builtin_prefetch(keys + ((int64_t)(r & INDEX_MASK) - 1) * n_words);
    }
    for (int64_t b = 0; b < nb; b++) {
        const uint64_t *succ = batch + b * n_words;
        const uint64_t tag = bhash[b] & TAG_MASK;
        uint64_t h = bhash[b] >> shift;
        int64_t found = -1;
        for (;;) {
            const uint64_t r = table[h];
            if (r == 0) break;
            if ((r & TAG_MASK) == tag) {
                const int64_t j = (int64_t)(r & INDEX_MASK) - 1;
                const uint64_t *kj = keys + j * n_words;
                int64_t w = 0;
                while (w < n_words && kj[w] == succ[w]) w++;
                if (w == n_words) {
                    found = j;
                    break;
                }
            }
            h = (h + 1) & mask;
        }
        if (found < 0) {
            if (st->n >= buf->max_states) {
                st->truncated = 1;
                continue;
            }
            for (int64_t w = 0; w < n_words; w++) keys[st->n * n_words + w] = succ[w];
            table[h] = tag | (uint64_t)(st->n + 1);
            buf->parent[st->n] = st->n_edges;
            found = st->n++;
        }
        const int64_t e = st->n_edges++;
        if (buf->src) buf->src[e] = (int32_t)s; /* NULL: the caller keeps rowptr only */
        buf->dst[e] = (int32_t)found;
        if (buf->trans_bytes == 2) ((int16_t *)buf->trans)[e] = (int16_t)btrans[b];
        else ((int32_t *)buf->trans)[e] = (int32_t)btrans[b];
    }
}

/* The search. Unlike the numba kernel it leaves bounds and counters[3] to
 * rtm_bounds (a state's fields are not always decoded here). */
int64_t rtm_bfs(const rtm_net *net, rtm_buffers *buf) {
    int64_t n = buf->counters[0], head = buf->counters[1], n_edges = buf->counters[2];
    int64_t max_total = buf->counters[3];
    const int64_t n_words = net->n_words, n_p = net->n_places, n_t = net->n_transitions;
    uint64_t mask = (uint64_t)buf->table_size - 1;
    int shift = table_shift(buf->table_size);
    uint64_t *keys = buf->keys, *table = buf->table;
    int64_t *m = calloc((size_t)n_p + 1, sizeof(int64_t));
    int64_t *touched = malloc(sizeof(int64_t) * ((size_t)n_p + 1));
    int64_t *stamp = malloc(sizeof(int64_t) * ((size_t)n_t + 1));
    int64_t *cand = malloc(sizeof(int64_t) * ((size_t)n_t + 1));
    uint64_t *batch = malloc(sizeof(uint64_t) * BATCH * (size_t)n_words);
    first_test *first = malloc(sizeof(first_test) * ((size_t)n_t + 1));
    uint64_t bhash[BATCH];
    int64_t btrans[BATCH], nb = 0;
    if (!m || !touched || !stamp || !cand || !batch || !first) {
        free(m), free(touched), free(stamp), free(cand), free(batch), free(first);
        return NO_MEMORY;
    }
    for (int64_t t = 0; t < n_t; t++) {
        const int64_t a = net->ft_ptr[t];
        const int tested = net->fast[t] && a < net->ft_ptr[t + 1];
        first[t] = (first_test){tested ? net->ft_word[a] : 0, tested ? net->ft_mask[a] : 0,
                                tested ? net->ft_val[a] : 0};
    }
    search_state st = {keys, table, buf, n, n_edges, n_words, 0, mask, shift};
    for (int64_t t = 0; t < n_t; t++) stamp[t] = -1;
    const int all_candidates = n_t <= SMALL_NET, one_word = n_words == 1;
    int64_t code = DONE;
    while (head < n) {
        if (buf->grows_here && n >= buf->pause_at) {
            code = PAUSE;
            break;
        }
        const int64_t s = head;
        const uint64_t *ks = keys + s * n_words;
        int64_t n_touched = 0;
        int decoded = 0;
        if (net->decode_always) n_touched = decode(net, ks, m, touched), decoded = 1;
        /* Candidates: every transition of a small net; otherwise the
         * consumers of the marked places and the input-free transitions. */
        int64_t n_cand = 0;
        if (all_candidates) {
            /* Every transition, less those whose first mask test fails:
             * written without a branch, since which pass is as good as
             * random to the branch predictor. */
            for (int64_t t = 0; t < n_t; t++) {
                cand[n_cand] = t;
                n_cand += (ks[first[t].word] & first[t].mask) == first[t].value;
            }
        } else {
            for (int64_t i = 0; i < n_touched; i++) {
                int64_t p = touched[i];
                for (int64_t a = net->cons_ptr[p]; a < net->cons_ptr[p + 1]; a++) {
                    int64_t t = net->cons_t[a];
                    if (stamp[t] != s) {
                        stamp[t] = s;
                        cand[n_cand++] = t;
                    }
                }
            }
            for (int64_t i = 0; i < net->n_free; i++) cand[n_cand++] = net->free_t[i];
        }
        if (n + n_cand > buf->key_rows || n_edges + n_cand > buf->edge_room ||
            10 * (n + n_cand) > 7 * buf->table_size) {
            if (!buf->grows_here || make_room(buf, n, n_edges, n_t)) {
                code = GROW;
                for (int64_t i = 0; i < n_touched; i++) m[touched[i]] = 0;
                break;
            }
            /* The blocks may have moved, the table has grown. */
            keys = buf->keys, table = buf->table;
            mask = (uint64_t)buf->table_size - 1, shift = table_shift(buf->table_size);
            st.keys = keys, st.table = table, st.mask = mask, st.shift = shift;
            ks = keys + s * n_words;
        }
        const int64_t n0 = n, e0 = n_edges;
        int truncated = 0, widen = 0;
        st.n = n, st.n_edges = n_edges, st.truncated = 0;
        buf->rowptr[s] = n_edges; /* the graph's CSR row pointer, as it is built */
        for (int64_t i = 0; i < n_cand; i++) {
            const int64_t t = cand[i];
            int ok = 1;
            if (net->fast[t]) {
                for (int64_t a = net->ft_ptr[t]; ok && a < net->ft_ptr[t + 1]; a++)
                    if ((ks[net->ft_word[a]] & net->ft_mask[a]) != net->ft_val[a]) ok = 0;
                if (!ok) continue;
                int spill = 0;
                for (int64_t a = net->fg_ptr[t]; a < net->fg_ptr[t + 1]; a++)
                    if (ks[net->fg_word[a]] & net->fg_mask[a]) spill = 1;
                if (spill && !decoded) n_touched = decode(net, ks, m, touched), decoded = 1;
                if (!spill) goto fire;
            } else {
                for (int64_t a = net->pre_ptr[t]; ok && a < net->pre_ptr[t + 1]; a++)
                    if (m[net->pre_idx[a]] < net->pre_w[a]) ok = 0;
                for (int64_t a = net->inh_ptr[t]; ok && a < net->inh_ptr[t + 1]; a++)
                    if (m[net->inh_idx[a]] >= net->inh_w[a]) ok = 0;
                for (int64_t a = net->cap_ptr[t]; ok && a < net->cap_ptr[t + 1]; a++)
                    if (m[net->cap_idx[a]] > net->cap_lim[a]) ok = 0;
            }
            if (!ok) continue;
            for (int64_t a = net->d_ptr[t]; a < net->d_ptr[t + 1]; a++) {
                int64_t p = net->d_idx[a];
                int64_t v = m[p] + net->d_val[a];
                if (v > net->field_max[p]) {
                    if (v > buf->need[p]) buf->need[p] = v;
                    widen = 1;
                }
            }
            if (widen) continue;
        fire:;
            /* The successor's key: the parent's plus t's packed change on
             * the words its arcs touch. Successors are looked up in batches:
             * their slots are prefetched first, so the table's cache misses
             * overlap instead of queueing one behind the other. */
            uint64_t *sk = batch + nb * n_words;
            if (one_word) {
                sk[0] = ks[0];
            } else {
                for (int64_t w = 0; w < n_words; w++) sk[w] = ks[w];
            }
            for (int64_t a = net->dk_ptr[t]; a < net->dk_ptr[t + 1]; a++)
                sk[net->dk_word[a]] += net->dk_val[a];
            bhash[nb] = key_hash(sk, n_words);
            btrans[nb] = t;
            __builtin_prefetch(table + (bhash[nb] >> shift));
            if (++nb == BATCH) {
                lookup_batch(&st, batch, bhash, btrans, nb, s);
                nb = 0;
            }
        }
        if (nb && !widen) lookup_batch(&st, batch, bhash, btrans, nb, s);
        nb = 0;
        n = st.n, n_edges = st.n_edges;
        if (st.truncated) truncated = 1;
        for (int64_t i = 0; i < n_touched; i++) m[touched[i]] = 0;
        if (widen) {
            /* Undo this state's expansion; the caller widens, re-encodes and
             * rebuilds the table from the states before n0. */
            n = n0, n_edges = e0;
            code = WIDEN;
            break;
        }
        if (truncated) {
            code = LIMIT;
            break;
        }
        head++;
    }
    buf->counters[0] = n, buf->counters[1] = head, buf->counters[2] = n_edges;
    buf->counters[3] = max_total;
    free(m), free(touched), free(stamp), free(cand), free(batch), free(first);
    return code;
}

/* Row pointers (n + 1) of edges sorted by source: out[v] = first edge of v. */
void rtm_csr_ptr(int64_t n_edges, const int32_t *src, int64_t n, int64_t *out) {
    int64_t v = 0;
    for (int64_t e = 0; e < n_edges; e++)
        while (v <= src[e]) out[v++] = e;
    while (v <= n) out[v++] = n_edges;
}

/* Strongly connected components of the graph with n states and CSR (ptr,
 * dst), by Tarjan's algorithm with an explicit call stack. label[v] gets v's
 * component (numbered in the order they close: reverse topological order);
 * the states of component c are members[comp_ptr[c] .. comp_ptr[c+1]-1]
 * (Tarjan pops them together). Returns the number of components, or -1 when
 * scratch memory cannot be had. */
/* When every state is reachable from state 0 (rooted), the component of 0
 * is exactly the set of states that reach 0: a breadth-first search from 0
 * over the reversed edges (a counting sort of the edges by target) finds
 * it. Its steps are independent of one another, so the processor overlaps
 * their cache misses, unlike the depth-first walk, where every step waits
 * for the one before; on a mostly reversible net this leaves the walk a
 * handful of states. Marks the states with in[v] = 1 and returns how many,
 * or -1 when memory for the reversed graph cannot be had. */
static int64_t reach_root(int64_t n, const int64_t *ptr, const int32_t *dst, uint8_t *in,
                          int32_t *queue) {
    const int64_t n_edges = ptr[n];
    /* The reversed graph by a counting sort that needs no cursor array:
     * counts, their sums (rptr[w + 1] = end of w's block), then a fill from
     * the last edge back to the first, each a step down from its target's
     * end, so that rptr[w + 1] ends at the start of w's block. */
    int64_t *rptr = calloc((size_t)n + 2, sizeof(int64_t));
    int32_t *rsrc = malloc(sizeof(int32_t) * ((size_t)n_edges + 1));
    if (!rptr || !rsrc) {
        free(rptr), free(rsrc);
        return -1;
    }
    for (int64_t e = 0; e < n_edges; e++) rptr[dst[e] + 1]++;
    for (int64_t v = 0; v < n; v++) rptr[v + 1] += rptr[v];
    for (int64_t v = n - 1; v >= 0; v--)
        for (int64_t e = ptr[v + 1] - 1; e >= ptr[v]; e--) rsrc[--rptr[dst[e] + 1]] = (int32_t)v;
    rptr[n + 1] = n_edges;
    const int64_t *start = rptr + 1; /* predecessors of w: rsrc[start[w] .. start[w + 1] - 1] */
    memset(in, 0, (size_t)n);
    int64_t head = 0, tail = 1;
    queue[0] = 0, in[0] = 1;
    while (head < tail) {
        /* Two steps ahead: the row pointers of a state 16 places on, the
         * predecessor list of one 8 places on (its pointers are in cache). */
        if (head + 16 < tail) __builtin_prefetch(start + queue[head + 16]);
        if (head + 8 < tail) __builtin_prefetch(rsrc + start[queue[head + 8]]);
        const int32_t w = queue[head++];
        for (int64_t r = start[w]; r < start[w + 1]; r++) __builtin_prefetch(in + rsrc[r]);
        for (int64_t r = start[w]; r < start[w + 1]; r++) {
            const int32_t u = rsrc[r];
            if (!in[u]) in[u] = 1, queue[tail++] = u;
        }
    }
    free(rptr), free(rsrc);
    return tail;
}

int64_t rtm_scc(int64_t n, const int64_t *ptr, const int32_t *dst, int64_t rooted,
                int32_t *label, int32_t *members, int64_t *comp_ptr) {
    int32_t *index = malloc(sizeof(int32_t) * ((size_t)n + 1));
    int32_t *low = malloc(sizeof(int32_t) * ((size_t)n + 1));
    int32_t *stack = malloc(sizeof(int32_t) * ((size_t)n + 1));
    int32_t *calls = malloc(sizeof(int32_t) * ((size_t)n + 1));
    int64_t *next = malloc(sizeof(int64_t) * ((size_t)n + 1));
    if (!index || !low || !stack || !calls || !next) {
        free(index), free(low), free(stack), free(calls), free(next);
        return -1;
    }
    for (int64_t v = 0; v < n; v++) index[v] = -1;
    int64_t counter = 0, n_comp = 0, sp = 0, done = 0;
    comp_ptr[0] = 0;
    if (rooted && n > 0) {
        uint8_t *in = malloc((size_t)n);
        if (!in) {
            free(index), free(low), free(stack), free(calls), free(next);
            return -1;
        }
        if (reach_root(n, ptr, dst, in, calls) > 0) {
            /* Component 0 is closed before the walk: its states get index
             * MAX, so they never lower a link and are never entered. */
            for (int64_t v = 0; v < n; v++)
                if (in[v]) label[v] = 0, index[v] = INT32_MAX, members[done++] = (int32_t)v;
            comp_ptr[++n_comp] = done;
        }
        free(in);
    }
    for (int64_t root = 0; root < n; root++) {
        if (index[root] >= 0) continue;
        int64_t top = 0;
        calls[0] = (int32_t)root, next[0] = ptr[root];
        for (int64_t f = ptr[root]; f < ptr[root + 1]; f++) __builtin_prefetch(index + dst[f]);
        index[root] = low[root] = (int32_t)counter++;
        stack[sp++] = (int32_t)root;
        while (top >= 0) {
            const int32_t v = calls[top];
            const int64_t e = next[top];
            if (e < ptr[v + 1]) {
                next[top] = e + 1;
                const int32_t w = dst[e];
                if (index[w] < 0) {
                    index[w] = low[w] = (int32_t)counter++;
                    stack[sp++] = w;
                    top++;
                    calls[top] = w, next[top] = ptr[w];
                    /* The successors' entries are read next: ask for them
                     * now, so their cache misses overlap. */
                    for (int64_t f = ptr[w]; f < ptr[w + 1]; f++) __builtin_prefetch(index + dst[f]);
                } else if (index[w] < low[v]) {
                    low[v] = index[w]; /* w is on the stack (a closed one has index MAX) */
                }
                continue;
            }
            if (low[v] == index[v]) {
                int32_t w;
                do {
                    w = stack[--sp];
                    label[w] = (int32_t)n_comp;
                    index[w] = INT32_MAX; /* closed: never lowers a link again */
                    members[done++] = w;
                } while (w != v);
                comp_ptr[++n_comp] = done;
            }
            top--;
            if (top >= 0 && low[v] < low[calls[top]]) low[calls[top]] = low[v];
        }
    }
    free(index), free(low), free(stack), free(calls), free(next);
    return n_comp;
}

/* The facts liveness and home markings need, from the components: bottom[c]
 * = no edge leaves c; fires[t] = t labels an edge; cyclic[t] = t labels an
 * edge inside a component; per_t[t] = the number of bottom components with
 * an edge labelled t. Returns the number of bottom components, -1 when
 * scratch memory cannot be had. */
int64_t rtm_liveness(int64_t n, int64_t n_comp, int64_t n_t, const int64_t *ptr,
                     const int32_t *dst, const void *trans, int64_t trans_bytes,
                     const int32_t *label, const int32_t *members, const int64_t *comp_ptr,
                     uint8_t *bottom, uint8_t *fires, uint8_t *cyclic, int64_t *per_t) {
    const int16_t *t16 = trans_bytes == 2 ? (const int16_t *)trans : NULL;
    const int32_t *t32 = trans_bytes == 2 ? NULL : (const int32_t *)trans;
    int64_t *stamp = malloc(sizeof(int64_t) * ((size_t)n_t + 1));
    if (!stamp) return -1;
    for (int64_t c = 0; c < n_comp; c++) bottom[c] = 1;
    for (int64_t t = 0; t < n_t; t++) fires[t] = cyclic[t] = 0, per_t[t] = 0, stamp[t] = -1;
    for (int64_t v = 0; v < n; v++) {
        const int32_t lv = label[v];
        for (int64_t e = ptr[v]; e < ptr[v + 1]; e++) {
            const int64_t t = t16 ? t16[e] : t32[e];
            fires[t] = 1;
            if (label[dst[e]] == lv) cyclic[t] = 1;
            else bottom[lv] = 0;
        }
    }
    int64_t n_bottom = 0;
    for (int64_t c = 0; c < n_comp; c++) {
        if (!bottom[c]) continue;
        n_bottom++;
        for (int64_t i = comp_ptr[c]; i < comp_ptr[c + 1]; i++) {
            const int32_t v = members[i];
            for (int64_t e = ptr[v]; e < ptr[v + 1]; e++) {
                const int64_t t = t16 ? t16[e] : t32[e];
                if (stamp[t] != c) stamp[t] = c, per_t[t]++;
            }
        }
    }
    free(stamp);
    return n_bottom;
}

/* For each pair k = (pa[k], pb[k]) of transitions, the first state (lowest
 * index) at which both label an out-edge, i.e. both are enabled; -1 when
 * none. pt_ptr/pt_pair list the pairs of each transition (CSR). Returns -1
 * when scratch memory cannot be had, else 0.
 *
 * One pass over the edges: each out-edge of state v stamps its transition
 * with v, then looks up the open pairs of that transition. A pair enabled
 * together at v is found at the later of its two edges, whose partner is
 * stamped by then; a transition whose pairs are all found is skipped. */
int64_t rtm_enabled_together(int64_t n, int64_t n_t, const int64_t *ptr, const void *trans,
                             int64_t trans_bytes, int64_t n_pairs, const int64_t *pa,
                             const int64_t *pb, const int64_t *pt_ptr, const int64_t *pt_pair,
                             int64_t *first) {
    const int16_t *t16 = trans_bytes == 2 ? (const int16_t *)trans : NULL;
    const int32_t *t32 = trans_bytes == 2 ? NULL : (const int32_t *)trans;
    int64_t *stamp = malloc(sizeof(int64_t) * ((size_t)n_t + 1));
    int64_t *t_open = malloc(sizeof(int64_t) * ((size_t)n_t + 1)); /* pairs of t not found yet */
    if (!stamp || !t_open) {
        free(stamp), free(t_open);
        return -1;
    }
    for (int64_t t = 0; t < n_t; t++) stamp[t] = -1, t_open[t] = pt_ptr[t + 1] - pt_ptr[t];
    for (int64_t k = 0; k < n_pairs; k++) first[k] = -1;
    int64_t left = n_pairs;
    for (int64_t v = 0; v < n && left > 0; v++) {
        for (int64_t e = ptr[v]; e < ptr[v + 1]; e++) {
            const int64_t t = t16 ? t16[e] : t32[e];
            stamp[t] = v;
            if (t_open[t] == 0) continue;
            for (int64_t a = pt_ptr[t]; a < pt_ptr[t + 1]; a++) {
                const int64_t k = pt_pair[a];
                if (first[k] >= 0) continue;
                const int64_t other = pa[k] == t ? pb[k] : pa[k];
                if (stamp[other] == v) first[k] = v, t_open[pa[k]]--, t_open[pb[k]]--, left--;
            }
        }
    }
    free(stamp), free(t_open);
    return 0;
}
