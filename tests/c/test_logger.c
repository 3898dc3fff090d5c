/* The FMI 2.0 logger of the integration tests. fmi2CallbackLogger is
 * printf-style and variadic, which stable Rust cannot define, so it is
 * written here: it formats the message like any FMI host would (so an FMU
 * that passed its text as the format would be caught) and hands the result
 * to the Rust sink stored at the start of the environment. */
#include <stdarg.h>
#include <stdio.h>

typedef void (*qimpc_sink)(void *env, const char *instance, int status,
                           const char *category, const char *message);

void qimpc_test_logger(void *env, const char *instance, int status,
                       const char *category, const char *format, ...) {
    char buf[16384];
    va_list ap;
    va_start(ap, format);
    vsnprintf(buf, sizeof buf, format, ap);
    va_end(ap);
    if (env) {
        (*(qimpc_sink *)env)(env, instance, status, category, buf);
    }
}
