/* Checks the source tree's two structural rules and prints the include graph:
 *
 *  1. Calls only go down. host/ has one folder a layer; a file may include the
 *     headers of its own layer and of the layers below it (the table below),
 *     and cli/ only the public header and its own. The graph of folders is
 *     then acyclic by construction; it is printed with --graph.
 *  2. No declarations hidden in .c files: a file-scope function prototype or
 *     `extern` declaration in a .c file (under host/, cli/, tools/, tests/)
 *     belongs in the header of its layer.
 *
 * Usage: cls_check_layers SOURCE_DIR [--graph]. Exit 0 when both hold, 1 with
 * one line a violation otherwise. Run by CTest (test "layers"). */
#define _XOPEN_SOURCE 700
#include <ftw.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* Layers from the bottom: each may include itself and those before it,
 * except where `below` says otherwise (device does not need io or physics). */
static const struct layer {
    const char *name;
    const char *below; /* the layers it may include, comma-separated */
} layers[] = {
    {"core", "core"},
    {"model", "core,model"},
    {"io", "core,model,io"},
    {"physics", "core,model,io,physics"},
    {"device", "core,model,device"},
    {"stages", "core,model,io,physics,device,stages"},
};
#define NLAYERS (sizeof layers / sizeof layers[0])

static int g_bad;
static int g_edges[NLAYERS][NLAYERS]; /* includes from layer i of layer j */

static int layer_index(const char *name, size_t len)
{
    for (size_t i = 0; i < NLAYERS; ++i)
        if (strlen(layers[i].name) == len && !strncmp(layers[i].name, name, len))
            return (int)i;
    return -1;
}

static int allowed(int from, const char *to)
{
    const char *list = layers[from].below;
    size_t n = strlen(to);
    for (const char *p = list; *p;) {
        const char *e = strchr(p, ',');
        size_t len = e ? (size_t)(e - p) : strlen(p);
        if (len == n && !strncmp(p, to, n))
            return 1;
        p += len + (e ? 1 : 0);
    }
    return 0;
}

/* The whole file, NUL-terminated (free it); NULL when it cannot be read. */
static char *read_text(const char *path)
{
    struct stat st;
    FILE *f = fopen(path, "rb");
    if (!f || fstat(fileno(f), &st) != 0 || st.st_size < 0) {
        if (f)
            fclose(f);
        return NULL;
    }
    size_t n = (size_t)st.st_size;
    char *text = malloc(n + 1);
    size_t got = text ? fread(text, 1, n, f) : 0;
    fclose(f);
    if (text && got == n) {
        text[n] = '\0';
        return text;
    }
    free(text);
    return NULL;
}

/* Rule 1 for one file: `layer` is the file's layer index, -2 for cli/, -1 for
 * anything else (tools and tests may include any layer). */
static void check_includes(const char *rel, const char *text, int layer)
{
    int line = 1;
    for (const char *p = text; *p; ++p) {
        if (*p == '\n') {
            ++line;
            continue;
        }
        if (p != text && p[-1] != '\n')
            continue;
        const char *q = p;
        while (*q == ' ' || *q == '\t')
            ++q;
        if (strncmp(q, "#include \"", 10))
            continue;
        const char *name = q + 10, *end = strchr(name, '"');
        if (!end)
            continue;
        const char *slash = memchr(name, '/', (size_t)(end - name));
        if (!slash)
            continue; /* the public header, cls_shared.h, or a sibling */
        int to = layer_index(name, (size_t)(slash - name));
        if (layer == -1 || to < 0)
            continue;
        if (layer == -2) {
            printf("%s:%d: the command-line tool includes the library's private %.*s\n", rel,
                   line, (int)(end - name), name);
            ++g_bad;
            continue;
        }
        g_edges[layer][to]++;
        if (!allowed(layer, layers[to].name)) {
            printf("%s:%d: %s/ includes %.*s: calls must go down (%s/ may include %s)\n", rel,
                   line, layers[layer].name, (int)(end - name), name, layers[layer].name,
                   layers[layer].below);
            ++g_bad;
        }
    }
}

/* Rule 2 for one .c file: file-scope statements ending in ';' that declare a
 * function (a '(' and no '=') or say `extern`. Comments, strings, character
 * constants and preprocessor lines are skipped. */
static void check_declarations(const char *rel, const char *text)
{
    int depth = 0, line = 1, start_line = 1;
    char stmt[4096];
    size_t len = 0;
    int bol = 1; /* at the beginning of a line (only blanks so far) */
    for (const char *p = text; *p; ++p) {
        char c = *p;
        if (c == '\n') {
            ++line;
            bol = 1;
            if (len > 0 && len < sizeof stmt - 1)
                stmt[len++] = ' ';
            continue;
        }
        if (bol && c == '#') { /* a preprocessor line, with its continuations */
            while (*p && !(*p == '\n' && p[-1] != '\\'))
                p++;
            if (!*p)
                break;
            --p;
            continue;
        }
        if (c != ' ' && c != '\t')
            bol = 0;
        if (c == '/' && p[1] == '*') {
            const char *e = strstr(p + 2, "*/");
            for (const char *q = p; q < (e ? e : p + strlen(p)); ++q)
                line += *q == '\n';
            if (!e)
                break;
            p = e + 1;
            continue;
        }
        if (c == '/' && p[1] == '/') {
            while (p[1] && p[1] != '\n')
                ++p;
            continue;
        }
        if (c == '"' || c == '\'') {
            for (++p; *p && *p != c; ++p) {
                if (*p == '\\' && p[1])
                    ++p;
                else if (*p == '\n')
                    ++line;
            }
            if (!*p)
                break;
            if (len < sizeof stmt - 1)
                stmt[len++] = 'S';
            continue;
        }
        if (c == '{') {
            ++depth;
            len = 0;
            continue;
        }
        if (c == '}') {
            if (depth > 0)
                --depth;
            len = 0;
            continue;
        }
        if (depth > 0)
            continue;
        if (len == 0 && (c == ' ' || c == '\t'))
            continue;
        if (len == 0)
            start_line = line;
        if (c == ';') {
            stmt[len] = '\0';
            int is_extern = !strncmp(stmt, "extern ", 7);
            int is_proto = strchr(stmt, '(') && !strchr(stmt, '=') && strncmp(stmt, "typedef", 7);
            if (is_extern || is_proto) {
                printf("%s:%d: a declaration in a .c file belongs in its layer's header: %.80s\n",
                       rel, start_line, stmt);
                ++g_bad;
            }
            len = 0;
            continue;
        }
        if (len < sizeof stmt - 1)
            stmt[len++] = c;
    }
}

static int ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix);
    return n >= m && !strcmp(s + n - m, suffix);
}

/* The file's layer from its path below the source root: the folder under
 * host/ (-1 for a file directly in host/ or an unknown folder, reported),
 * -2 under cli/, -1 elsewhere. */
static int layer_of(const char *rel, int *known)
{
    *known = 1;
    if (!strncmp(rel, "cli/", 4))
        return -2;
    if (strncmp(rel, "host/", 5))
        return -1;
    const char *slash = strchr(rel + 5, '/');
    int l = slash ? layer_index(rel + 5, (size_t)(slash - (rel + 5))) : -1;
    *known = l >= 0;
    return l;
}

static size_t g_root_len;

static int visit(const char *path, const struct stat *st, int type, struct FTW *ftw)
{
    (void)st;
    (void)ftw;
    if (type != FTW_F)
        return 0;
    const char *rel = path + g_root_len + 1;
    int c_file = ends_with(rel, ".c");
    if (!c_file && !ends_with(rel, ".cpp") && !ends_with(rel, ".h"))
        return 0;
    int known, layer = layer_of(rel, &known);
    if (!known) {
        printf("%s: a source file outside the layers of host/ (%s)\n", rel,
               "core, model, io, physics, device, stages");
        ++g_bad;
        return 0;
    }
    char *text = read_text(path);
    if (!text) {
        printf("%s: cannot be read\n", rel);
        ++g_bad;
        return 0;
    }
    check_includes(rel, text, layer);
    if (c_file)
        check_declarations(rel, text);
    free(text);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: cls_check_layers SOURCE_DIR [--graph]\n");
        return 2;
    }
    static const char *const trees[] = {"host", "cli", "tools", "tests"};
    g_root_len = strlen(argv[1]);
    for (size_t i = 0; i < sizeof trees / sizeof trees[0]; ++i) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", argv[1], trees[i]);
        if (nftw(path, visit, 16, FTW_PHYS) != 0 && !strcmp(trees[i], "host")) {
            printf("%s: cannot be walked\n", path);
            ++g_bad;
        }
    }
    if (argc > 2 && !strcmp(argv[2], "--graph")) {
        printf("include graph of host/ (folder -> folders it includes, with counts):\n");
        for (size_t i = 0; i < NLAYERS; ++i) {
            printf("  %-8s ->", layers[i].name);
            for (size_t j = 0; j < NLAYERS; ++j)
                if (g_edges[i][j] && j != i)
                    printf(" %s (%d)", layers[j].name, g_edges[i][j]);
            printf("\n");
        }
    }
    if (g_bad) {
        printf("check_layers: %d violation%s\n", g_bad, g_bad == 1 ? "" : "s");
        return 1;
    }
    printf("check_layers: includes go down only; no declarations in .c files\n");
    return 0;
}
