/* The FMI 2.0 logger callback of the host.
 *
 * fmi2CallbackLogger is C-variadic (printf-style), and defining a variadic
 * function is not stable Rust. This shim formats the message with vsnprintf
 * and hands the text to a non-variadic Rust sink. The component environment
 * the host passes to fmi2Instantiate points to a struct whose first member
 * is that sink.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*qimpc_log_sink)(void *env, const char *instance, int status,
                               const char *category, const char *message);

struct qimpc_log_env {
    qimpc_log_sink sink;
};

void qimpc_fmu_logger(void *env, const char *instance, int status,
                      const char *category, const char *format, ...) {
    struct qimpc_log_env *e = (struct qimpc_log_env *)env;
    char stack[1024];
    char *heap;
    va_list ap;
    int n;

    if (e == NULL || e->sink == NULL) {
        return;
    }
    if (format == NULL) {
        e->sink(env, instance, status, category, "");
        return;
    }
    va_start(ap, format);
    n = vsnprintf(stack, sizeof stack, format, ap);
    va_end(ap);
    if (n < 0) {
        /* An invalid format: pass it on unformatted rather than lose it. */
        e->sink(env, instance, status, category, format);
        return;
    }
    if ((size_t)n < sizeof stack) {
        e->sink(env, instance, status, category, stack);
        return;
    }
    heap = (char *)malloc((size_t)n + 1);
    if (heap == NULL) {
        e->sink(env, instance, status, category, stack); /* truncated */
        return;
    }
    va_start(ap, format);
    vsnprintf(heap, (size_t)n + 1, format, ap);
    va_end(ap);
    e->sink(env, instance, status, category, heap);
    free(heap);
}
