/* The command-line programs' shared helpers (tool_csv.c). */
#ifndef XHAP_TOOL_CSV_H
#define XHAP_TOOL_CSV_H
#include <stddef.h>

extern const char *tool_name; /* the program's, for its error lines */

/* "NAME: WHAT: MSG" on stderr, exit 2 */
void tool_die(const char *msg, const char *what);

/* a non-negative integer option value, or exit 2 */
long tool_count(const char *s, const char *opt);

typedef struct {
    double *col[16];
    size_t n, cap;
} tool_table;

/* the wanted columns (at most 16) of a CSV with a header row ('#' lines skipped); the first
 * `required` must be there, missing optional ones stay NULL; every value a number, or exit 2 */
void tool_read_csv(const char *path, const char **names, int nwant, int required,
                   tool_table *t);

#endif
