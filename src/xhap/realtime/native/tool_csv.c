/* What the command-line programs (replay.c, operator.c) share: one-line errors, integer
 * options, and the columns of a CSV with a header row. Not part of the library. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tool_csv.h"

#define MAX_COLS 64

void tool_die(const char *msg, const char *what) {
    fprintf(stderr, "%s: %s%s%s\n", tool_name, what ? what : "", what ? ": " : "", msg);
    exit(2);
}

void tool_read_csv(const char *path, const char **names, int nwant, int required,
                   tool_table *t) {
    FILE *fh = fopen(path, "r");
    if (!fh) tool_die(strerror(errno), path);
    char line[8192];
    int idx[16], ncols = 0, have_header = 0;
    size_t lineno = 0;
    memset(t, 0, sizeof *t);
    while (fgets(line, sizeof line, fh)) {
        lineno++;
        size_t len = strlen(line);
        if (len == sizeof line - 1 && line[len - 1] != '\n') tool_die("line too long", path);
        if (line[0] == '#' || line[0] == '\n' || line[0] == '\r') continue;
        char *fields[MAX_COLS];
        int nf = 0;
        line[strcspn(line, "\r\n")] = 0;
        for (char *s = line; nf < MAX_COLS;) { /* empty fields kept: they are errors below */
            fields[nf++] = s;
            char *comma = strchr(s, ',');
            if (!comma) break;
            *comma = 0;
            s = comma + 1;
        }
        if (!have_header) {
            for (int w = 0; w < nwant; w++) {
                idx[w] = -1;
                for (int c = 0; c < nf; c++)
                    if (!strcmp(fields[c], names[w])) idx[w] = c;
                if (idx[w] < 0 && w < required) {
                    char msg[128];
                    snprintf(msg, sizeof msg, "missing column %s", names[w]);
                    tool_die(msg, path);
                }
            }
            ncols = nf, have_header = 1;
            continue;
        }
        if (nf != ncols) {
            char msg[96];
            snprintf(msg, sizeof msg, "line %zu has %d fields, the header %d", lineno, nf, ncols);
            tool_die(msg, path);
        }
        if (t->n == t->cap) {
            t->cap = t->cap ? 2 * t->cap : 4096;
            for (int w = 0; w < nwant; w++)
                if (idx[w] >= 0 && !(t->col[w] = realloc(t->col[w], t->cap * sizeof(double))))
                    tool_die("out of memory", path);
        }
        for (int w = 0; w < nwant; w++) {
            if (idx[w] < 0) continue;
            char *end;
            t->col[w][t->n] = strtod(fields[idx[w]], &end);
            if (end == fields[idx[w]] || *end) {
                char msg[128];
                snprintf(msg, sizeof msg, "line %zu: %s is not a number", lineno, names[w]);
                tool_die(msg, path);
            }
        }
        t->n++;
    }
    fclose(fh);
    if (!have_header || !t->n) tool_die("no rows", path);
}

long tool_count(const char *s, const char *opt) {
    char *end;
    errno = 0;
    const long v = strtol(s, &end, 10);
    if (end == s || *end || errno || v < 0) tool_die("expects a non-negative integer", opt);
    return v;
}
