/* The FMU stage's fmi2CallbackLogger (FMI 2.0, section 2.1.5): formats the FMU's message with its
 * printf-style arguments, prints it to stderr under the stage's name, and keeps the last one (and
 * its status) in the sink that the instance's componentEnvironment points to, so that the stage
 * can name it when a call fails. Stable Rust cannot define a C variadic function, hence this file.
 * The sink's layout is mirrored by `LogSink` in ffi.rs. No allocation. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    char prefix[64];      /* the stage's process name, e.g. "qc-controller" */
    char message[1024];   /* the last message, formatted, NUL-terminated */
    int status;           /* its fmi2Status */
    unsigned long long count;
} qcb_log_sink;

static const char *status_name(fmi2Status s) {
    switch (s) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    }
    return "fmi2Status(?)";
}

void qcb_fmi2_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                     fmi2String category, fmi2String message, ...) {
    qcb_log_sink *sink = (qcb_log_sink *)env;
    char buf[sizeof sink->message];
    va_list ap;
    va_start(ap, message);
    if (message != NULL) {
        vsnprintf(buf, sizeof buf, message, ap);
    } else {
        buf[0] = '\0';
    }
    va_end(ap);
    if (sink != NULL) {
        memcpy(sink->message, buf, sizeof buf);
        sink->status = (int)status;
        sink->count++;
    }
    fprintf(stderr, "%s: FMU %s [%s] %s: %s\n", sink != NULL ? sink->prefix : "qc-stage",
            instance != NULL ? instance : "?", category != NULL ? category : "",
            status_name(status), buf);
}

/* The callback as the standard types it (the compiler checks the shim against fmi2CallbackLogger);
 * the Rust side reads this pointer. */
const fmi2CallbackLogger qcb_fmi2_logger_fn = qcb_fmi2_logger;
