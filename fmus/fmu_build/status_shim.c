/*
 * status_shim.c - the FMI 2.0 entry points of every project FMU (Linux).
 *
 * pythonfmu's export library (shipped beside this one as <id>_pythonfmu.so) runs the
 * Python slave. It cannot return fmi2Error, it drops log messages unless the importer
 * switched logging on, and after a Python exception it has released the Python instance
 * while keeping the pointer (any later call, even fmi2FreeInstance, uses freed memory).
 * This shim forwards every call to it and:
 *
 *   - returns fmi2Error for a call during which the Python side logged a message that
 *     starts with "fmi2Error: " (fmus/fmu_runtime: bad input, refused parameters, an
 *     impossible step; the Python side never lets an exception through), and logs
 *     that message alone; the instance stays usable (e.g. for fmi2SetFMUstate);
 *   - after a genuine fmi2Fatal refuses every further call on that instance, and frees
 *     only its own part, so a careless importer cannot crash on freed memory;
 *   - keeps the inner library logging and passes warnings and errors to the host's
 *     logger whatever loggingOn says, fmi2OK messages only when logging is on (FMI 2.0:
 *     loggingOn controls debug logging, not error reports);
 *   - escapes '%' as "%%": the message is the format string, since not every host
 *     expands variadic arguments (FMPy's ctypes logger does not);
 *   - shuts pythonfmu's Python state down at exit() before pythonfmu's own static
 *     destructors run (see `finalize_at_exit` below);
 *   - in a host that has no Python runtime (one that is not Python), loads the Python the
 *     FMU was built for before pythonfmu's library, or says in one fmi2Fatal line what is
 *     missing and what to set (see `ensure_python_runtime` below);
 *   - refuses a NULL or non-UTF-8 fmi2String in fmi2SetString (pythonfmu's fmi2Fatal);
 *   - guards the FMU state calls (see "FMU states" below): it checks serialised bytes
 *     (magic, format, this instance's GUID, length, CRC-32) before Python sees them, and
 *     hands out only its own wrappers of pythonfmu's states, so that a pointer it did not
 *     make (another FMU's state, a freed one) is refused without being dereferenced.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#ifndef INNER_LIBRARY_SUFFIX
#define INNER_LIBRARY_SUFFIX "_pythonfmu.so"
#endif

static const char ERROR_MARKER[] = "fmi2Error: ";

/* The inner library's FMI functions. */
typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} InnerApi;

static InnerApi inner;
static void (*inner_finalize)(void);  /* pythonfmu's finalizePythonInterpreter */
static char inner_load_error[1024] = "";
static char model_identifier[256] = "";  /* this library's file name less ".so" */
static pthread_once_t inner_once = PTHREAD_ONCE_INIT;

/* One instance: the inner component and the callbacks the inner library calls. */
typedef struct {
    fmi2Component component;
    fmi2CallbackFunctions host;        /* the importer's callbacks */
    fmi2CallbackFunctions for_inner;   /* ours, handed to the inner library (must outlive it) */
    char *instance_name;
    char *guid;                        /* fmuGUID of fmi2Instantiate: the FMU its states belong to */
    fmi2Boolean logging_on;
    int error_marked;                  /* the current call reported an fmi2Error */
    int dead;                          /* the inner instance answered fmi2Fatal */
} Shim;

#define RESOLVE(field, symbol)                                                     \
    do {                                                                           \
        *(void **)(&inner.field) = dlsym(handle, symbol);                          \
        if (!inner.field) {                                                        \
            snprintf(inner_load_error, sizeof inner_load_error,                    \
                     "status shim: %s lacks %s", path, symbol);                    \
            return;                                                                \
        }                                                                          \
    } while (0)

/* pythonfmu 0.7's export library keeps its Python state in a namespace-scope
 * `std::shared_ptr<PyState> pyState` and releases it from an ELF destructor
 * (`onLibraryUnload` -> `finalizePythonInterpreter()` -> `pyState = nullptr`). At exit()
 * the C++ static destructor of `pyState` runs first (it was registered with __cxa_atexit
 * when the library loaded) and frees the PyState; `_dl_fini` then runs the ELF
 * destructor, which writes into the freed block: a use-after-free in every FMU, which
 * glibc notices or not depending on the heap layout ("corrupted double-linked list").
 *
 * Registered with atexit() after the library is loaded, `finalizePythonInterpreter` runs
 * before that static destructor (exit handlers run in reverse order of registration),
 * while `pyState` is alive; the two later calls then see a null pointer and do nothing.
 * An exit handler of a shared object also runs when the object is dlclose'd, which would
 * shut Python down under FMUs that still live: the shim is pinned (RTLD_NODELETE) so
 * that the handler runs at exit() only. */
static void run_inner_finalize(void) {
    if (inner_finalize) inner_finalize();
}

static void finalize_at_exit(void *handle, const char *self_path) {
    *(void **)(&inner_finalize) = dlsym(handle, "finalizePythonInterpreter");
    if (!inner_finalize) return;  /* another export library: nothing to repair */
    if (!dlopen(self_path, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE)) {
        inner_finalize = NULL;    /* cannot pin the shim: leave pythonfmu's order as it is */
        return;
    }
    if (atexit(run_inner_finalize) != 0) inner_finalize = NULL;
}

static void load_inner(void) {
    Dl_info self;
    if (!dladdr((void *)&load_inner, &self) || !self.dli_fname) {
        snprintf(inner_load_error, sizeof inner_load_error, "status shim: cannot locate itself");
        return;
    }
    char path[4096];
    snprintf(path, sizeof path, "%s", self.dli_fname);
    const char *base = strrchr(path, '/');
    snprintf(model_identifier, sizeof model_identifier, "%.*s", (int)sizeof model_identifier - 1, base ? base + 1 : path);
    size_t stem = strlen(model_identifier);
    if (stem > 3 && strcmp(model_identifier + stem - 3, ".so") == 0) model_identifier[stem - 3] = '\0';
    size_t n = strlen(path);
    if (n > 3 && strcmp(path + n - 3, ".so") == 0) path[n - 3] = '\0';
    strncat(path, INNER_LIBRARY_SUFFIX, sizeof path - strlen(path) - 1);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        const char *why = dlerror();
        /* pythonfmu needs the Python runtime in the process: a host that is not Python must
           preload libpython (naokick host-env prints how) */
        const char *hint = strstr(why, "undefined symbol: _Py") || strstr(why, "undefined symbol: Py")
            ? "; this host has no Python runtime loaded: set LD_PRELOAD to libpython3.x.so and PYTHONPATH "
              "to that Python's sys.path (`naokick host-env` prints both)"
            : "";
        snprintf(inner_load_error, sizeof inner_load_error, "status shim: %s%s", why, hint);
        return;
    }
    RESOLVE(Instantiate, "fmi2Instantiate");
    RESOLVE(FreeInstance, "fmi2FreeInstance");
    RESOLVE(SetDebugLogging, "fmi2SetDebugLogging");
    RESOLVE(SetupExperiment, "fmi2SetupExperiment");
    RESOLVE(EnterInitializationMode, "fmi2EnterInitializationMode");
    RESOLVE(ExitInitializationMode, "fmi2ExitInitializationMode");
    RESOLVE(Terminate, "fmi2Terminate");
    RESOLVE(Reset, "fmi2Reset");
    RESOLVE(GetReal, "fmi2GetReal");
    RESOLVE(GetInteger, "fmi2GetInteger");
    RESOLVE(GetBoolean, "fmi2GetBoolean");
    RESOLVE(GetString, "fmi2GetString");
    RESOLVE(SetReal, "fmi2SetReal");
    RESOLVE(SetInteger, "fmi2SetInteger");
    RESOLVE(SetBoolean, "fmi2SetBoolean");
    RESOLVE(SetString, "fmi2SetString");
    RESOLVE(GetFMUstate, "fmi2GetFMUstate");
    RESOLVE(SetFMUstate, "fmi2SetFMUstate");
    RESOLVE(FreeFMUstate, "fmi2FreeFMUstate");
    RESOLVE(SerializedFMUstateSize, "fmi2SerializedFMUstateSize");
    RESOLVE(SerializeFMUstate, "fmi2SerializeFMUstate");
    RESOLVE(DeSerializeFMUstate, "fmi2DeSerializeFMUstate");
    RESOLVE(GetDirectionalDerivative, "fmi2GetDirectionalDerivative");
    RESOLVE(SetRealInputDerivatives, "fmi2SetRealInputDerivatives");
    RESOLVE(GetRealOutputDerivatives, "fmi2GetRealOutputDerivatives");
    RESOLVE(DoStep, "fmi2DoStep");
    RESOLVE(CancelStep, "fmi2CancelStep");
    RESOLVE(GetStatus, "fmi2GetStatus");
    RESOLVE(GetRealStatus, "fmi2GetRealStatus");
    RESOLVE(GetIntegerStatus, "fmi2GetIntegerStatus");
    RESOLVE(GetBooleanStatus, "fmi2GetBooleanStatus");
    RESOLVE(GetStringStatus, "fmi2GetStringStatus");
    finalize_at_exit(handle, self.dli_fname);
}

/* ---- the Python runtime of a host that is not Python ---------------------------------------
 *
 * pythonfmu's export library needs a libpython in the process and does not link one. A Python
 * host (FMPy, libcosimpy, ecospy) has one, and so has a host started with LD_PRELOAD=libpython:
 * `Py_IsInitialized` is then found in the process' global scope, and the shim changes nothing.
 * Otherwise the shim loads the Python the FMU was built for, recorded by the builder in
 * resources/python_runtime.txt (format in its first lines; fmus/fmu_build/python_runtime.py),
 * with RTLD_GLOBAL, so that pythonfmu's library links against it. pythonfmu starts that Python
 * (Py_Initialize on a thread of its own) at the first fmi2Instantiate, from the environment:
 * for that call only, the shim sets PYTHONPATH to the host's own PYTHONPATH, if any, then the
 * recorded sys.path (such an interpreter reads no .pth files), and PYTHONHOME to the recorded
 * home unless the host set one (otherwise Python looks for `python3` on the host's PATH and takes
 * that one's standard library), then restores both for the host and its children.
 * NAOKICK_LIBPYTHON names another libpython to load; the recorded paths go with the recorded
 * library only. */

#define RUNTIME_RECORD "python_runtime.txt"

typedef struct {
    char file[4096];                   /* .../resources/python_runtime.txt */
    char version[64];                  /* "3.11" */
    char libpython[4096];
    char home[8192];
    char *paths;                       /* the recorded sys.path, ':'-joined (malloc'd), or NULL */
} RecordedPython;

static pthread_mutex_t runtime_mutex = PTHREAD_MUTEX_INITIALIZER;
static int runtime_ready;              /* the host's own runtime was found, or the shim loaded one */
static int (*loaded_is_initialized)(void);  /* Py_IsInitialized of the libpython the shim loaded */
static char *start_paths;              /* the recorded sys.path for the interpreter's start, or NULL */
static char *start_home;               /* the recorded PYTHONHOME, or NULL */

/* The folder a file:// URI names (percent-decoded), as pythonfmu reads fmuResourceLocation;
 * 0 if it names none. */
static int folder_of_uri(const char *uri, char *folder, size_t size) {
    if (!uri || strncmp(uri, "file:", 5) != 0) return 0;
    const char *p = uri + 5;
    if (strncmp(p, "//", 2) == 0) {
        p += 2;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    }
    if (*p != '/') return 0;
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        unsigned int byte;
        if (p[0] == '%' && sscanf(p + 1, "%2x", &byte) == 1) {
            folder[n++] = (char)byte;
            p += 2;
        } else {
            folder[n++] = *p;
        }
    }
    folder[n] = '\0';
    return 1;
}

/* <fmu>/resources: from the host's fmuResourceLocation, else beside binaries/linux64/ of the shim */
static void resources_folder(const char *resource_location, char *folder, size_t size) {
    if (folder_of_uri(resource_location, folder, size)) return;
    Dl_info self;
    folder[0] = '\0';
    if (!dladdr((void *)&resources_folder, &self) || !self.dli_fname) return;
    snprintf(folder, size, "%s", self.dli_fname);
    for (int up = 0; up < 3; up++) {
        char *slash = strrchr(folder, '/');
        if (!slash) return;
        *slash = '\0';
    }
    strncat(folder, "/resources", size - strlen(folder) - 1);
}

/* Reads the record; 0, or an errno value when the file cannot be read. */
static int read_recorded_python(const char *folder, RecordedPython *record) {
    memset(record, 0, sizeof *record);
    if (snprintf(record->file, sizeof record->file, "%s/" RUNTIME_RECORD, folder) >= (int)sizeof record->file)
        return ENAMETOOLONG;
    FILE *f = fopen(record->file, "r");
    if (!f) return errno ? errno : ENOENT;
    char *line = NULL;
    size_t capacity = 0, paths_length = 0;
    ssize_t n;
    while ((n = getline(&line, &capacity, f)) > 0) {
        if (line[n - 1] == '\n') line[--n] = '\0';
        char *value = strchr(line, ' ');
        if (line[0] == '#' || !value) continue;
        *value++ = '\0';
        if (strcmp(line, "version") == 0) {
            int major = 0, minor = 0;
            if (sscanf(value, "%d.%d", &major, &minor) == 2)
                snprintf(record->version, sizeof record->version, "%d.%d", major, minor);
        } else if (strcmp(line, "libpython") == 0) {
            snprintf(record->libpython, sizeof record->libpython, "%s", value);
        } else if (strcmp(line, "home") == 0) {
            snprintf(record->home, sizeof record->home, "%s", value);
        } else if (strcmp(line, "path") == 0) {
            size_t length = strlen(value);
            char *grown = realloc(record->paths, paths_length + length + 2);
            if (!grown) break;
            record->paths = grown;
            if (paths_length) record->paths[paths_length++] = ':';
            memcpy(record->paths + paths_length, value, length + 1);
            paths_length += length;
        }
    }
    free(line);
    fclose(f);
    return 0;
}

/* snprintf for a message that may be cut short */
static void say(char *out, size_t size, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(out, size, format, args);
    va_end(args);
}

/* What to tell the user whenever the shim cannot provide the runtime. */
static void what_to_set(const RecordedPython *record, char *hint, size_t size) {
    snprintf(hint, size, "set NAOKICK_LIBPYTHON (or LD_PRELOAD) to a shared libpython%s and PYTHONPATH to the "
             "sys.path of a Python that has this FMU's requirements (`naokick host-env` prints both)",
             record->version[0] ? record->version : "3.x");
}

/* The host has no Python runtime: load the recorded one (or NAOKICK_LIBPYTHON). 0, or 1 with a
 * one-line message in `error`. Called with runtime_mutex held. */
static int load_recorded_python(const char *resource_location, char *error, size_t size) {
    char folder[4096], hint[512];
    RecordedPython record;
    resources_folder(resource_location, folder, sizeof folder);
    int failed = read_recorded_python(folder, &record);
    what_to_set(&record, hint, sizeof hint);
    if (failed) {
        say(error, size, "status shim: this host has no Python runtime, and %s, which names the Python this "
            "FMU was built for, cannot be read (%s): %s", record.file, strerror(failed), hint);
        free(record.paths);
        return 1;
    }
    const char *override = getenv("NAOKICK_LIBPYTHON");
    int overridden = override && override[0];
    const char *library = overridden ? override : record.libpython;
    if (!library[0]) {
        say(error, size, "status shim: this host has no Python runtime, and the Python this FMU was built "
            "for has no shared libpython (%s): %s", record.file, hint);
    } else if (access(library, R_OK) != 0) {
        int why = errno;
        if (overridden)
            say(error, size, "status shim: this host has no Python runtime, and NAOKICK_LIBPYTHON = %s cannot "
                "be read (%s): %s", library, strerror(why), hint);
        else
            say(error, size, "status shim: this host has no Python runtime, and the one this FMU was built for "
                "is missing: %s (%s; recorded in %s): %s", library, strerror(why), record.file, hint);
    } else {
        void *handle = dlopen(library, RTLD_NOW | RTLD_GLOBAL);
        *(void **)(&loaded_is_initialized) = handle ? dlsym(handle, "Py_IsInitialized") : NULL;
        if (!loaded_is_initialized) {
            say(error, size, "status shim: this host has no Python runtime, and %s is not a libpython (%s): %s",
                library, handle ? "no Py_IsInitialized" : dlerror(), hint);
        } else {
            char same_a[4096], same_b[4096];
            int recorded = !overridden || (realpath(override, same_a) && realpath(record.libpython, same_b)
                                           && strcmp(same_a, same_b) == 0);
            if (recorded) {
                start_paths = record.paths;
                record.paths = NULL;
                start_home = record.home[0] ? strdup(record.home) : NULL;
            }
            runtime_ready = 1;
        }
    }
    free(record.paths);
    return !runtime_ready;
}

/* 0 when the process has a Python runtime (the host's, or now the recorded one); else 1 and why. */
static int ensure_python_runtime(const char *resource_location, char *error, size_t size) {
    pthread_mutex_lock(&runtime_mutex);
    if (!runtime_ready && dlsym(RTLD_DEFAULT, "Py_IsInitialized")) runtime_ready = 1;  /* the host's own */
    int failed = runtime_ready ? 0 : load_recorded_python(resource_location, error, size);
    pthread_mutex_unlock(&runtime_mutex);
    return failed;
}

/* The environment the interpreter starts from, set around the inner fmi2Instantiate that starts it. */
typedef struct {
    int active;
    char *pythonpath, *pythonhome;     /* the host's values (strdup'd), NULL when unset */
} StartEnvironment;

static char *copy_of_variable(const char *name) {
    const char *value = getenv(name);
    return value ? strdup(value) : NULL;
}

static void restore_variable(const char *name, char *value) {
    if (value) setenv(name, value, 1);
    else unsetenv(name);
    free(value);
}

static void enter_start_environment(StartEnvironment *saved) {
    saved->active = 0;
    pthread_mutex_lock(&runtime_mutex);
    /* the host's own Python, or the loaded one started already (by an earlier instance): nothing to set */
    if (!loaded_is_initialized || loaded_is_initialized()) {
        pthread_mutex_unlock(&runtime_mutex);
        return;
    }
    saved->active = 1;
    saved->pythonpath = copy_of_variable("PYTHONPATH");
    saved->pythonhome = copy_of_variable("PYTHONHOME");
    if (start_paths) {
        const char *user = saved->pythonpath && saved->pythonpath[0] ? saved->pythonpath : NULL;
        size_t length = (user ? strlen(user) + 1 : 0) + strlen(start_paths) + 1;
        char *joined = malloc(length);
        if (joined) {
            snprintf(joined, length, "%s%s%s", user ? user : "", user ? ":" : "", start_paths);
            setenv("PYTHONPATH", joined, 1);
            free(joined);
        }
    }
    if (start_home && !(saved->pythonhome && saved->pythonhome[0])) setenv("PYTHONHOME", start_home, 1);
}

static void leave_start_environment(StartEnvironment *saved) {
    if (!saved->active) return;
    restore_variable("PYTHONPATH", saved->pythonpath);
    restore_variable("PYTHONHOME", saved->pythonhome);
    pthread_mutex_unlock(&runtime_mutex);
}

/* `message` for the host's logger, whose format string it is: '%' doubled (as shim_logger does). */
static void log_verbatim(const fmi2CallbackFunctions *functions, fmi2String instance_name, fmi2Status status,
                         const char *category, const char *message) {
    if (!functions || !functions->logger) return;
    char escaped[2 * 2048 + 1];
    size_t n = 0;
    for (const char *p = message; *p && n + 2 < sizeof escaped; p++) {
        if (*p == '%') escaped[n++] = '%';
        escaped[n++] = *p;
    }
    escaped[n] = '\0';
    functions->logger(functions->componentEnvironment, instance_name, status, category, escaped);
}

/* Pass `text` to the host's logger with '%' escaped as "%%". */
static void log_escaped(Shim *shim, fmi2String instance_name, fmi2Status status, fmi2String category,
                        const char *text) {
    size_t n = strlen(text), percents = 0;
    for (size_t i = 0; i < n; i++) percents += text[i] == '%';
    char *escaped = malloc(n + percents + 1);
    if (!escaped) return;
    char *out = escaped;
    for (size_t i = 0; i < n; i++) {
        *out++ = text[i];
        if (text[i] == '%') *out++ = '%';
    }
    *out = '\0';
    shim->host.logger(shim->host.componentEnvironment, instance_name ? instance_name : shim->instance_name,
                      status, category ? category : "logAll", escaped);
    free(escaped);
}

/* The logger the inner library calls. pythonfmu passes the message as the format string
 * with no arguments, so it is used verbatim. */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String instance_name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *shim = (Shim *)env;
    if (!shim || !shim->host.logger) return;
    const char *text = message ? message : "";
    if (strncmp(text, ERROR_MARKER, sizeof ERROR_MARKER - 1) == 0) {
        shim->error_marked = 1;
        status = fmi2Error;
        category = "logStatusError";
        text += sizeof ERROR_MARKER - 1;
    }
    if (status == fmi2OK && !shim->logging_on) return;
    log_escaped(shim, instance_name, status, category, text);
}

/* A message of the shim's own, "<model> '<instance>': " + the formatted text, always shown. */
static void shim_log(Shim *shim, fmi2Status status, const char *format, ...) {
    if (!shim || !shim->host.logger) return;
    char text[2048];
    int used = snprintf(text, sizeof text, "%s '%s': ", model_identifier, shim->instance_name);
    if (used < 0 || (size_t)used >= sizeof text) used = 0;
    va_list args;
    va_start(args, format);
    vsnprintf(text + used, sizeof text - (size_t)used, format, args);
    va_end(args);
    log_escaped(shim, NULL, status, status >= fmi2Error ? "logStatusError" : "logAll", text);
}

static fmi2Status finish(Shim *shim, fmi2Status status) {
    if (status == fmi2Fatal) {
        shim->dead = 1;
    } else if (shim->error_marked && status < fmi2Error) {
        status = fmi2Error;
    }
    shim->error_marked = 0;
    return status;
}

static fmi2Status refuse_dead(Shim *shim) {
    if (shim->host.logger)
        shim->host.logger(shim->host.componentEnvironment, shim->instance_name, fmi2Fatal, "logStatusFatal",
                          "this instance had a fatal error; only fmi2FreeInstance is allowed");
    return fmi2Fatal;
}

#define SHIM(c) ((Shim *)(c))
#define FORWARD(call)                                 \
    do {                                              \
        Shim *shim = SHIM(c);                         \
        if (!shim) return fmi2Error;                  \
        if (shim->dead) return refuse_dead(shim);     \
        shim->error_marked = 0;                       \
        return finish(shim, inner.call);              \
    } while (0)

/* ---- FMU states ------------------------------------------------------------------------
 *
 * pythonfmu 0.7 hands out the Python object of `_get_fmu_state` itself as the fmi2FMUstate,
 * casts whatever pointer a host passes back to a PyObject (fmi2SetFMUstate, ...FreeFMUstate,
 * ...SerializeFMUstate), and answers fmi2Fatal for any exception in `_fmu_state_from_bytes`,
 * which it calls on the class, with no instance to log to. So the shim:
 *
 *   - wraps every state it hands out in a StateBox (magic, the owner's GUID, pythonfmu's
 *     state) and keeps the live boxes in a registry: a pointer that is not in it (another
 *     FMU's state, a freed one, garbage) is refused with fmi2Error and never dereferenced;
 *     a state of another instance of this FMU with the same GUID is accepted;
 *   - checks serialised bytes before Python sees them (layout of fmus/fmu_runtime/
 *     state_codec.py: magic, format, CRC-32 of the payload, its length, GUID, model
 *     identifier), then asks the Python side for the bytes of what it decoded: a state it
 *     accepted gives the bytes back, one it refused gives STATE_REJECTED_MAGIC + the reason,
 *     which is logged and answered with fmi2Error;
 *   - serialises each state once (the size and the bytes come from the same copy) and never
 *     copies more than it has into the host's buffer;
 *   - frees an instance's states with it (fmi2FreeInstance frees all its memory).
 */
#define STATE_BOX_MAGIC 0x5453544bu      /* "KTST" */
#define STATE_FORMAT_VERSION 1u
#define STATE_NAME_FIELD 64
#define STATE_HEADER_SIZE (8 + 4 + 4 + 8 + 2 * STATE_NAME_FIELD)
static const unsigned char STATE_MAGIC[8] = {'N', 'K', 'F', 'M', 'U', 'S', 'T', '\0'};
static const unsigned char STATE_REJECTED_MAGIC[8] = {'N', 'K', 'R', 'E', 'J', 'C', 'T', '\0'};

typedef struct {
    uint32_t magic;          /* STATE_BOX_MAGIC while registered */
    Shim *owner;             /* the instance that made `inner`; it frees the box at the latest */
    char *guid;              /* the GUID of the FMU the state belongs to */
    fmi2FMUstate inner;      /* pythonfmu's state (a Python object) */
    fmi2Byte *bytes;         /* its serialised form once asked for, else NULL */
    size_t size;
} StateBox;

static pthread_mutex_t states_lock = PTHREAD_MUTEX_INITIALIZER;
static StateBox **live_states;
static size_t live_count, live_capacity;

static uint32_t crc_table[256];
static pthread_once_t crc_once = PTHREAD_ONCE_INIT;

static void make_crc_table(void) {  /* CRC-32 of zlib and PNG: reflected polynomial 0xEDB88320 */
    for (uint32_t i = 0; i < 256; i++) {
        uint32_t c = i;
        for (int k = 0; k < 8; k++) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        crc_table[i] = c;
    }
}

static uint32_t crc32_of(const unsigned char *data, size_t n) {
    pthread_once(&crc_once, make_crc_table);
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) c = crc_table[(c ^ data[i]) & 0xFF] ^ (c >> 8);
    return c ^ 0xFFFFFFFFu;
}

static uint64_t little_endian(const unsigned char *p, int bytes) {
    uint64_t v = 0;
    for (int i = bytes - 1; i >= 0; i--) v = (v << 8) | p[i];
    return v;
}

/* A NUL-padded name field of the header as a C string; 0 if it is not one. */
static int name_field(const unsigned char *field, char out[STATE_NAME_FIELD + 1]) {
    memcpy(out, field, STATE_NAME_FIELD);
    out[STATE_NAME_FIELD] = '\0';
    size_t n = strlen(out);
    if (n == STATE_NAME_FIELD) return 0;
    for (size_t i = n; i < STATE_NAME_FIELD; i++)
        if (field[i] != 0) return 0;
    return 1;
}

/* NULL if `bytes` are a serialised state of this instance's FMU, else why not (in `why`). */
static const char *state_header_problem(const Shim *shim, const fmi2Byte *data, size_t size, char *why, size_t n) {
    const unsigned char *bytes = (const unsigned char *)data;
    char guid[STATE_NAME_FIELD + 1], model[STATE_NAME_FIELD + 1];
    if (!bytes || size < STATE_HEADER_SIZE) {
        snprintf(why, n, "%zu bytes are too short for a serialised FMU state (its header alone has %d)", size,
                 STATE_HEADER_SIZE);
    } else if (memcmp(bytes, STATE_MAGIC, sizeof STATE_MAGIC) != 0) {
        snprintf(why, n, "these bytes are not a serialised FMU state of this project (no magic number)");
    } else if (little_endian(bytes + 8, 4) != STATE_FORMAT_VERSION) {
        snprintf(why, n, "state format %llu, this FMU reads format %u",
                 (unsigned long long)little_endian(bytes + 8, 4), STATE_FORMAT_VERSION);
    } else if (little_endian(bytes + 16, 8) != size - STATE_HEADER_SIZE) {
        snprintf(why, n, "the header announces %llu payload bytes, there are %zu (truncated or padded)",
                 (unsigned long long)little_endian(bytes + 16, 8), size - STATE_HEADER_SIZE);
    } else if (!name_field(bytes + 24, guid) || !name_field(bytes + 24 + STATE_NAME_FIELD, model)) {
        snprintf(why, n, "the header's GUID or model identifier is not NUL-padded text");
    } else if (strcmp(model, model_identifier) != 0) {
        snprintf(why, n, "state of %s (guid %s) given to %s (guid %s)", model, guid, model_identifier, shim->guid);
    } else if (strcmp(guid, shim->guid) != 0) {
        snprintf(why, n, "state of another build of %s (guid %s), this instance's guid is %s", model, guid,
                 shim->guid);
    } else if (crc32_of(bytes + STATE_HEADER_SIZE, size - STATE_HEADER_SIZE) != little_endian(bytes + 12, 4)) {
        snprintf(why, n, "the payload's CRC-32 does not match its header (corrupted)");
    } else {
        return NULL;
    }
    return why;
}

static int register_state(StateBox *box) {
    pthread_mutex_lock(&states_lock);
    int ok = 1;
    if (live_count == live_capacity) {
        size_t capacity = live_capacity ? 2 * live_capacity : 16;
        StateBox **grown = realloc(live_states, capacity * sizeof *grown);
        if (grown) {
            live_states = grown;
            live_capacity = capacity;
        } else {
            ok = 0;
        }
    }
    if (ok) {
        box->magic = STATE_BOX_MAGIC;
        live_states[live_count++] = box;
    }
    pthread_mutex_unlock(&states_lock);
    return ok;
}

/* The registered box at address `pointer`, compared as a number only; NULL if none. */
static StateBox *registered(const void *pointer) {
    StateBox *found = NULL;
    pthread_mutex_lock(&states_lock);
    for (size_t i = 0; i < live_count && !found; i++)
        if ((const void *)live_states[i] == pointer) found = live_states[i];
    pthread_mutex_unlock(&states_lock);
    return found && found->magic == STATE_BOX_MAGIC ? found : NULL;
}

static void unregister_state(StateBox *box) {
    pthread_mutex_lock(&states_lock);
    for (size_t i = 0; i < live_count; i++) {
        if (live_states[i] == box) {
            live_states[i] = live_states[--live_count];
            break;
        }
    }
    box->magic = 0;
    pthread_mutex_unlock(&states_lock);
}

/* A state of this FMU that `shim` may use, or NULL after logging why not (`call` names the call). */
static StateBox *usable_state(Shim *shim, fmi2FMUstate state, const char *call) {
    StateBox *box = registered(state);
    if (!box) {
        shim_log(shim, fmi2Error, "%s refused: %p is not a live FMU state of %s (another FMU's, a freed one, or "
                 "none); it was not read", call, state, model_identifier);
    } else if (strcmp(box->guid, shim->guid) != 0) {
        shim_log(shim, fmi2Error, "%s refused: the state belongs to guid %s, this instance is guid %s", call,
                 box->guid, shim->guid);
        box = NULL;
    }
    return box;
}

/* Release pythonfmu's state and the cached bytes of a box (through `via`, unless it is dead,
 * when the Python object is left alone: pythonfmu has released that instance). */
static void release_inner(StateBox *box, Shim *via) {
    if (box->inner && via && !via->dead) inner.FreeFMUstate(via->component, &box->inner);
    box->inner = NULL;
    free(box->bytes);
    box->bytes = NULL;
    box->size = 0;
}

static void free_box(StateBox *box, Shim *via) {
    release_inner(box, via);
    free(box->guid);
    free(box);
}

/* A new box of `inner_state` owned by `shim`, registered; NULL (inner state released) if out of memory. */
static StateBox *new_box(Shim *shim, fmi2FMUstate inner_state) {
    StateBox *box = calloc(1, sizeof *box);
    if (box) {
        box->owner = shim;
        box->inner = inner_state;
        box->guid = strdup(shim->guid);
    }
    if (!box || !box->guid || !register_state(box)) {
        if (box)
            free_box(box, shim);
        else if (inner_state)
            inner.FreeFMUstate(shim->component, &inner_state);
        shim_log(shim, fmi2Error, "out of memory for an FMU state");
        return NULL;
    }
    return box;
}

/* Put a state pythonfmu just made into *state: into the box already there if it is a live
 * state of this FMU (FMI 2.0: the host passes one back for re-use), else into a new one. */
static fmi2Status hand_out(Shim *shim, fmi2FMUstate inner_state, fmi2FMUstate *state) {
    StateBox *box = *state ? registered(*state) : NULL;
    if (box && strcmp(box->guid, shim->guid) == 0) {
        release_inner(box, shim);
        box->inner = inner_state;
        box->owner = shim;
        return fmi2OK;
    }
    box = new_box(shim, inner_state);
    if (!box) return fmi2Error;
    *state = box;
    return fmi2OK;
}

/* The box's serialised bytes, made once; fmi2Error (logged) if the Python side could not
 * give a state's bytes: then it gave STATE_REJECTED_MAGIC and the reason. */
static fmi2Status state_bytes(Shim *shim, StateBox *box, const char *call) {
    if (box->bytes) return fmi2OK;
    size_t n = 0;
    shim->error_marked = 0;
    fmi2Status status = finish(shim, inner.SerializedFMUstateSize(shim->component, box->inner, &n));
    if (status >= fmi2Error) return status;
    fmi2Byte *bytes = malloc(n ? n : 1);
    if (!bytes) {
        shim_log(shim, fmi2Error, "%s: out of memory for %zu bytes of FMU state", call, n);
        return fmi2Error;
    }
    status = finish(shim, inner.SerializeFMUstate(shim->component, box->inner, bytes, n));
    if (status >= fmi2Error) {
        free(bytes);
        return status;
    }
    if (n >= STATE_HEADER_SIZE && memcmp(bytes, STATE_MAGIC, sizeof STATE_MAGIC) == 0) {
        box->bytes = bytes;
        box->size = n;
        return fmi2OK;
    }
    size_t skip = sizeof STATE_REJECTED_MAGIC;
    if (n >= skip && memcmp(bytes, STATE_REJECTED_MAGIC, skip) == 0)
        shim_log(shim, fmi2Error, "%s refused: %.*s", call, (int)(n - skip < 1500 ? n - skip : 1500),
                 (const char *)bytes + skip);
    else
        shim_log(shim, fmi2Error, "%s refused: the state's %zu serialised bytes lack their header", call, n);
    free(bytes);
    return fmi2Error;
}

/* Free every state `shim` owns (at fmi2FreeInstance). */
static void free_states_of(Shim *shim) {
    for (;;) {
        StateBox *box = NULL;
        pthread_mutex_lock(&states_lock);
        for (size_t i = 0; i < live_count && !box; i++) {
            if (live_states[i]->owner == shim) {
                box = live_states[i];
                live_states[i] = live_states[--live_count];
                box->magic = 0;
            }
        }
        pthread_mutex_unlock(&states_lock);
        if (!box) return;
        free_box(box, shim);
    }
}

/* ---- FMI 2.0 API ---------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    char runtime_error[2048];
    if (ensure_python_runtime(fmuResourceLocation, runtime_error, sizeof runtime_error)) {
        log_verbatim(functions, instanceName, fmi2Fatal, "logStatusFatal", runtime_error);
        return NULL;
    }
    pthread_once(&inner_once, load_inner);
    if (inner_load_error[0] || !inner.Instantiate) {
        log_verbatim(functions, instanceName, fmi2Fatal, "logStatusFatal",
                     inner_load_error[0] ? inner_load_error : "status shim: not loaded");
        return NULL;
    }
    if (!functions) return NULL;
    Shim *shim = calloc(1, sizeof(Shim));
    if (!shim) return NULL;
    shim->host = *functions;
    shim->for_inner = *functions;
    shim->for_inner.logger = shim_logger;
    shim->for_inner.componentEnvironment = shim;
    shim->instance_name = strdup(instanceName ? instanceName : "");
    shim->guid = strdup(fmuGUID ? fmuGUID : "");
    shim->logging_on = loggingOn;
    if (shim->instance_name && shim->guid) {
        StartEnvironment environment;
        enter_start_environment(&environment);
        shim->component = inner.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &shim->for_inner,
                                            visible, fmi2True);
        leave_start_environment(&environment);
    }
    if (!shim->component) {
        free(shim->guid);
        free(shim->instance_name);
        free(shim);
        return NULL;
    }
    return shim;
}

void fmi2FreeInstance(fmi2Component c) {
    Shim *shim = SHIM(c);
    if (!shim) return;
    free_states_of(shim);                                   /* its FMU states die with it */
    if (!shim->dead) inner.FreeInstance(shim->component);  /* a dead one would double-free */
    free(shim->guid);
    free(shim->instance_name);
    free(shim);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    (void)nCategories;
    (void)categories;
    shim->logging_on = loggingOn;
    return fmi2OK;  /* the inner library keeps logging; the shim filters */
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FORWARD(SetupExperiment(shim->component, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(EnterInitializationMode(shim->component)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(ExitInitializationMode(shim->component)); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(Terminate(shim->component)); }
fmi2Status fmi2Reset(fmi2Component c) { FORWARD(Reset(shim->component)); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    FORWARD(GetReal(shim->component, vr, nvr, value));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    FORWARD(GetInteger(shim->component, vr, nvr, value));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    FORWARD(GetBoolean(shim->component, vr, nvr, value));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    FORWARD(GetString(shim->component, vr, nvr, value));
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    FORWARD(SetReal(shim->component, vr, nvr, value));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    FORWARD(SetInteger(shim->component, vr, nvr, value));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    FORWARD(SetBoolean(shim->component, vr, nvr, value));
}
/* Length of the UTF-8 sequence at p (1-4), or 0 if it is not one Python's strict decoder takes
 * (overlong forms, surrogates and code points past U+10FFFF are not). */
static int utf8_sequence(const unsigned char *p) {
    if (p[0] < 0x80) return 1;
    if (p[0] >= 0xC2 && p[0] <= 0xDF) return (p[1] & 0xC0) == 0x80 ? 2 : 0;
    if (p[0] >= 0xE0 && p[0] <= 0xEF) {
        unsigned char low = p[0] == 0xE0 ? 0xA0 : 0x80, high = p[0] == 0xED ? 0x9F : 0xBF;
        return p[1] >= low && p[1] <= high && (p[2] & 0xC0) == 0x80 ? 3 : 0;
    }
    if (p[0] >= 0xF0 && p[0] <= 0xF4) {
        unsigned char low = p[0] == 0xF0 ? 0x90 : 0x80, high = p[0] == 0xF4 ? 0x8F : 0xBF;
        return p[1] >= low && p[1] <= high && (p[2] & 0xC0) == 0x80 && (p[3] & 0xC0) == 0x80 ? 4 : 0;
    }
    return 0;
}

/* The byte offset of the first byte of `text` that is not UTF-8, or -1 if it all is. */
static long not_utf8_at(const char *text) {
    const unsigned char *p = (const unsigned char *)text;
    for (const unsigned char *at = p; *at;) {
        int n = utf8_sequence(at);
        if (!n) return (long)(at - p);
        at += n;
    }
    return -1;
}

/* pythonfmu makes a Python str of every value and answers fmi2Fatal (the instance is lost) for a
 * NULL pointer or bytes that are not UTF-8: refused here, naming the value reference. */
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    if (shim->dead) return refuse_dead(shim);
    for (size_t i = 0; i < nvr && vr && value; i++) {
        long at = value[i] ? not_utf8_at(value[i]) : -1;
        if (!value[i]) {
            shim_log(shim, fmi2Error, "fmi2SetString: the value of valueReference %u is NULL, not a string", vr[i]);
            return fmi2Error;
        }
        if (at >= 0) {
            shim_log(shim, fmi2Error, "fmi2SetString: the value of valueReference %u is not UTF-8 text (byte %ld "
                     "is 0x%02x)", vr[i], at, (unsigned char)value[i][at]);
            return fmi2Error;
        }
    }
    shim->error_marked = 0;
    return finish(shim, inner.SetString(shim->component, vr, nvr, value));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    if (shim->dead) return refuse_dead(shim);
    if (!state) {
        shim_log(shim, fmi2Error, "fmi2GetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    fmi2FMUstate made = NULL;
    shim->error_marked = 0;
    fmi2Status status = finish(shim, inner.GetFMUstate(shim->component, &made));
    if (status >= fmi2Error) {
        if (made && !shim->dead) inner.FreeFMUstate(shim->component, &made);
        return status;
    }
    fmi2Status handed = hand_out(shim, made, state);
    return handed > status ? handed : status;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    if (shim->dead) return refuse_dead(shim);
    StateBox *box = usable_state(shim, state, "fmi2SetFMUstate");
    if (!box) return fmi2Error;
    shim->error_marked = 0;
    return finish(shim, inner.SetFMUstate(shim->component, box->inner));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    if (shim->dead) return refuse_dead(shim);
    if (!state || !*state) return fmi2OK;  /* FMI 2.0: nothing to free */
    StateBox *box = usable_state(shim, *state, "fmi2FreeFMUstate");
    if (!box) return fmi2Error;
    unregister_state(box);
    free_box(box, shim);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    if (shim->dead) return refuse_dead(shim);
    StateBox *box = usable_state(shim, state, "fmi2SerializedFMUstateSize");
    if (!box) return fmi2Error;
    if (!size) {
        shim_log(shim, fmi2Error, "fmi2SerializedFMUstateSize: size is NULL");
        return fmi2Error;
    }
    fmi2Status status = state_bytes(shim, box, "fmi2SerializedFMUstateSize");
    if (status < fmi2Error) *size = box->size;
    return status;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    if (shim->dead) return refuse_dead(shim);
    StateBox *box = usable_state(shim, state, "fmi2SerializeFMUstate");
    if (!box) return fmi2Error;
    fmi2Status status = state_bytes(shim, box, "fmi2SerializeFMUstate");
    if (status >= fmi2Error) return status;
    if (!serializedState || size < box->size) {
        shim_log(shim, fmi2Error, "fmi2SerializeFMUstate: a buffer of %zu bytes cannot take the state's %zu "
                 "(fmi2SerializedFMUstateSize)", serializedState ? size : (size_t)0, box->size);
        return fmi2Error;
    }
    memcpy(serializedState, box->bytes, box->size);
    return status;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state) {
    Shim *shim = SHIM(c);
    if (!shim) return fmi2Error;
    if (shim->dead) return refuse_dead(shim);
    char why[512];
    if (!state) {
        shim_log(shim, fmi2Error, "fmi2DeSerializeFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (state_header_problem(shim, serializedState, size, why, sizeof why)) {
        shim_log(shim, fmi2Error, "fmi2DeSerializeFMUstate refused: %s", why);
        return fmi2Error;
    }
    fmi2FMUstate made = NULL;
    shim->error_marked = 0;
    fmi2Status status = finish(shim, inner.DeSerializeFMUstate(shim->component, serializedState, size, &made));
    if (status >= fmi2Error) {
        if (made && !shim->dead) inner.FreeFMUstate(shim->component, &made);
        return status;
    }
    /* a box of its own first: the bytes tell whether the Python side accepted the payload */
    StateBox *box = new_box(shim, made);
    if (!box) return fmi2Error;
    fmi2Status checked = state_bytes(shim, box, "fmi2DeSerializeFMUstate");
    if (checked >= fmi2Error) {
        unregister_state(box);
        free_box(box, shim);
        return checked;
    }
    StateBox *reuse = *state ? registered(*state) : NULL;
    if (reuse && reuse != box && strcmp(reuse->guid, shim->guid) == 0) {  /* re-use the host's box */
        release_inner(reuse, shim);
        reuse->inner = box->inner;
        reuse->bytes = box->bytes;
        reuse->size = box->size;
        reuse->owner = shim;
        box->inner = NULL;
        box->bytes = NULL;
        unregister_state(box);
        free_box(box, shim);
    } else {
        *state = box;
    }
    return checked > status ? checked : status;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    FORWARD(GetDirectionalDerivative(shim->component, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown));
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    FORWARD(SetRealInputDerivatives(shim->component, vr, nvr, order, value));
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    FORWARD(GetRealOutputDerivatives(shim->component, vr, nvr, order, value));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    FORWARD(DoStep(shim->component, currentCommunicationPoint, communicationStepSize,
                   noSetFMUStatePriorToCurrentPoint));
}
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(CancelStep(shim->component)); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    FORWARD(GetStatus(shim->component, s, value));
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    FORWARD(GetRealStatus(shim->component, s, value));
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    FORWARD(GetIntegerStatus(shim->component, s, value));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    FORWARD(GetBooleanStatus(shim->component, s, value));
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    FORWARD(GetStringStatus(shim->component, s, value));
}
