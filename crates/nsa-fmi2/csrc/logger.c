/* The importer's fmi2CallbackLogger. The callback is variadic (a printf format and its
 * arguments), which stable Rust cannot define, so this shim formats the message with
 * vsnprintf and forwards the finished text to a Rust function.
 *
 * The componentEnvironment the importer passes to fmi2Instantiate points to a struct whose
 * first member is that Rust function; no symbol of the Rust side is referenced by name, so
 * the link order of this object and the Rust crate does not matter. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*nsa_fmi2_forward_fn)(void *env, const char *instance, int status,
                                    const char *category, const char *message);

typedef struct {
    nsa_fmi2_forward_fn forward;
} nsa_fmi2_env_head;

void nsa_fmi2_logger(void *env, const char *instance, int status, const char *category,
                     const char *message, ...) {
    char small[1024];
    va_list ap, ap2;
    int n;
    if (env == NULL) return;
    nsa_fmi2_forward_fn forward = ((nsa_fmi2_env_head *)env)->forward;
    if (forward == NULL) return;
    if (message == NULL) {
        forward(env, instance, status, category, "");
        return;
    }
    va_start(ap, message);
    va_copy(ap2, ap);
    n = vsnprintf(small, sizeof small, message, ap);
    va_end(ap);
    if (n < 0) {
        forward(env, instance, status, category, message);
    } else if ((size_t)n < sizeof small) {
        forward(env, instance, status, category, small);
    } else {
        char *big = (char *)malloc((size_t)n + 1);
        if (big != NULL) {
            vsnprintf(big, (size_t)n + 1, message, ap2);
            forward(env, instance, status, category, big);
            free(big);
        } else {
            forward(env, instance, status, category, small);
        }
    }
    va_end(ap2);
}
