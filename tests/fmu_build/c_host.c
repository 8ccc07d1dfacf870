/*
 * c_host.c - a minimal FMI 2.0 co-simulation host in C, for the tests: a host that is not Python.
 *
 * It loads one unpacked FMU's Linux binary with dlopen and makes the FMI calls named on its command
 * line, in that order, printing the watched variables as CSV on stdout and the FMU's log messages on
 * stderr. Built by tests/fmu_build/c_host.py with the FMI headers FMPy ships.
 *
 *   c_host FMU_DIR [--identifier ID] [--guid GUID] [--name NAME] [--logging] [--keep-going] CALL...
 *
 * CALL (each one FMI call, or a few):
 *   instantiate | setup[=START] | enter | exit | terminate | reset | free
 *   step-size=H                       the communication step of the next steps (default 0.01)
 *   step=N                            N calls of fmi2DoStep from the current time, a CSV row after each
 *   set-real=VR:VALUE[,VR:VALUE...]   also set-integer=, set-boolean= (0/1); set-string=VR:TEXT (one)
 *   watch-real=VR[,VR...]             columns of the CSV; also watch-integer=, watch-boolean=, watch-string=
 *   row                               one CSV row now (time, then the watched variables)
 *   getenv=NAME                       print "c_host: NAME=value" (or "c_host: NAME unset") on stderr
 *   save-state=FILE                   the FMU state into FILE (get, serialise, free: fmusim's
 *                                     --final-fmu-state-file); load-state=FILE the reverse (deserialise,
 *                                     set, free: its --initial-fmu-state-file)
 *
 * The CSV's header is `time,real:VR,integer:VR,...` in the order watched, printed with the first row;
 * Reals with 17 significant digits (they read back exactly), Booleans as 0/1, Strings quoted.
 * Exit status: 0 when every call returned fmi2OK or fmi2Warning; 1 when one returned another status
 * (or fmi2Instantiate NULL): the host says which on stderr and stops, or with --keep-going carries on
 * with the next call (even with a NULL instance: hostile sequences are what it is for); 2 for a bad
 * command line or an FMU that does not load.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2DoStepTYPE *DoStep;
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
} Api;

typedef struct {
    char type;                         /* 'r', 'i', 'b', 's' */
    fmi2ValueReference vr;
} Column;

static Api api;
static fmi2Component component;
static Column columns[4096];
static size_t n_columns;
static int header_printed;
static double start_time, step_size = 0.01;
static long steps_taken;

static const char *status_name(fmi2Status s) {
    static const char *names[] = {"fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"};
    return s >= 0 && s <= fmi2Pending ? names[s] : "an unknown status";
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s] %s %s: ", status_name(status), instance ? instance : "", category ? category : "");
    va_list args;
    va_start(args, message);
    vfprintf(stderr, message ? message : "", args);
    va_end(args);
    fputc('\n', stderr);
}

static int fail(const char *what, const char *detail) {
    fprintf(stderr, "c_host: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    return 2;
}

/* The value of attribute `name` of the first element `element` in `xml` (a minimal scan, enough for
 * a modelDescription.xml), or NULL. */
static char *attribute(const char *xml, const char *element, const char *name) {
    char open[128], key[128];
    snprintf(open, sizeof open, "<%s", element);
    snprintf(key, sizeof key, " %s=\"", name);
    const char *at = strstr(xml, open);
    if (!at) return NULL;
    const char *end = strchr(at, '>');
    const char *found = strstr(at, key);
    if (!found || (end && found > end)) return NULL;
    found += strlen(key);
    const char *close = strchr(found, '"');
    return close ? strndup(found, (size_t)(close - found)) : NULL;
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    rewind(f);
    char *text = calloc((size_t)size + 1, 1);
    if (text && fread(text, 1, (size_t)size, f) != (size_t)size) {
        free(text);
        text = NULL;
    }
    fclose(f);
    return text;
}

/* file:// URI of a folder, percent-encoding what is not unreserved or '/' */
static void file_uri(const char *path, char *uri, size_t size) {
    static const char hex[] = "0123456789ABCDEF";
    size_t n = (size_t)snprintf(uri, size, "file://");
    for (const unsigned char *p = (const unsigned char *)path; *p && n + 4 < size; p++) {
        if ((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') || strchr("/-._~", *p)) {
            uri[n++] = (char)*p;
        } else {
            uri[n++] = '%';
            uri[n++] = hex[*p >> 4];
            uri[n++] = hex[*p & 15];
        }
    }
    uri[n] = '\0';
}

static void print_string(const char *text) {
    putchar('"');
    for (const char *p = text ? text : ""; *p; p++) {
        if (*p == '"') putchar('"');
        putchar(*p);
    }
    putchar('"');
}

static fmi2Status print_row(void) {
    if (!header_printed) {
        static const char *type_names[] = {['r'] = "real", ['i'] = "integer", ['b'] = "boolean", ['s'] = "string"};
        printf("time");
        for (size_t i = 0; i < n_columns; i++) printf(",%s:%u", type_names[(int)columns[i].type], columns[i].vr);
        putchar('\n');
        header_printed = 1;
    }
    printf("%.17g", start_time + (double)steps_taken * step_size);
    fmi2Status worst = fmi2OK;
    for (size_t i = 0; i < n_columns; i++) {
        fmi2Status s = fmi2OK;
        const fmi2ValueReference vr[1] = {columns[i].vr};
        putchar(',');
        switch (columns[i].type) {
        case 'r': { fmi2Real v = 0; s = api.GetReal(component, vr, 1, &v); printf("%.17g", v); break; }
        case 'i': { fmi2Integer v = 0; s = api.GetInteger(component, vr, 1, &v); printf("%d", v); break; }
        case 'b': { fmi2Boolean v = 0; s = api.GetBoolean(component, vr, 1, &v); printf("%d", v ? 1 : 0); break; }
        default: { fmi2String v = NULL; s = api.GetString(component, vr, 1, &v); print_string(v); break; }
        }
        if (s > worst) worst = s;
    }
    putchar('\n');
    fflush(stdout);
    return worst;
}

static int watch(char type, const char *list) {
    char *copy = strdup(list), *save = NULL;
    for (char *item = strtok_r(copy, ",", &save); item; item = strtok_r(NULL, ",", &save)) {
        char *end;
        unsigned long vr = strtoul(item, &end, 10);
        if (*end || end == item || n_columns == sizeof columns / sizeof *columns) {
            free(copy);
            return 0;
        }
        columns[n_columns++] = (Column){type, (fmi2ValueReference)vr};
    }
    free(copy);
    return 1;
}

/* set-<type>=VR:VALUE,...: returns the call's status, or -1 for a malformed list */
static int set_values(char type, const char *list) {
    if (type == 's') {
        const char *colon = strchr(list, ':');
        if (!colon) return -1;
        fmi2ValueReference vr[1] = {(fmi2ValueReference)strtoul(list, NULL, 10)};
        fmi2String value[1] = {colon + 1};
        return api.SetString(component, vr, 1, value);
    }
    char *copy = strdup(list), *save = NULL;
    int worst = fmi2OK;
    for (char *item = strtok_r(copy, ",", &save); item; item = strtok_r(NULL, ",", &save)) {
        char *colon = strchr(item, ':'), *end;
        if (!colon) { worst = -1; break; }
        *colon = '\0';
        const fmi2ValueReference vr[1] = {(fmi2ValueReference)strtoul(item, &end, 10)};
        int s;
        if (type == 'r') { const fmi2Real v[1] = {strtod(colon + 1, &end)}; s = api.SetReal(component, vr, 1, v); }
        else if (type == 'i') { const fmi2Integer v[1] = {(fmi2Integer)strtol(colon + 1, &end, 10)}; s = api.SetInteger(component, vr, 1, v); }
        else { const fmi2Boolean v[1] = {strtol(colon + 1, &end, 10) != 0}; s = api.SetBoolean(component, vr, 1, v); }
        if (*end) { worst = -1; break; }
        if (s > worst) worst = s;
    }
    free(copy);
    return worst;
}

/* save-state=FILE: returns the worst status, *fmi_call the call that gave it (-1: FILE not written) */
static int save_state(const char *file, const char **fmi_call) {
    fmi2FMUstate state = NULL;
    size_t size = 0;
    int s = api.GetFMUstate(component, &state);
    *fmi_call = "fmi2GetFMUstate";
    if (s <= fmi2Warning) {
        s = api.SerializedFMUstateSize(component, state, &size);
        *fmi_call = "fmi2SerializedFMUstateSize";
    }
    fmi2Byte *bytes = s <= fmi2Warning ? malloc(size ? size : 1) : NULL;
    if (bytes) {
        s = api.SerializeFMUstate(component, state, bytes, size);
        *fmi_call = "fmi2SerializeFMUstate";
        FILE *f = s <= fmi2Warning ? fopen(file, "wb") : NULL;
        if (f) {
            if (fwrite(bytes, 1, size, f) != size) s = -1;
            if (fclose(f) != 0) s = -1;
        } else if (s <= fmi2Warning) {
            s = -1;
        }
        free(bytes);
    }
    if (state) api.FreeFMUstate(component, &state);
    return s;
}

/* load-state=FILE: as save_state, the other way */
static int load_state(const char *file, const char **fmi_call) {
    FILE *f = fopen(file, "rb");
    if (!f) return -1;
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    rewind(f);
    fmi2Byte *bytes = malloc(size > 0 ? (size_t)size : 1);
    int s = bytes && fread(bytes, 1, (size_t)size, f) == (size_t)size ? fmi2OK : -1;
    fclose(f);
    fmi2FMUstate state = NULL;
    if (s == fmi2OK) {
        s = api.DeSerializeFMUstate(component, bytes, (size_t)size, &state);
        *fmi_call = "fmi2DeSerializeFMUstate";
    }
    if (s >= 0 && s <= fmi2Warning) {
        s = api.SetFMUstate(component, state);
        *fmi_call = "fmi2SetFMUstate";
    }
    if (state) api.FreeFMUstate(component, &state);
    free(bytes);
    return s;
}

static char type_of(const char *name) {
    if (!strcmp(name, "real")) return 'r';
    if (!strcmp(name, "integer")) return 'i';
    if (!strcmp(name, "boolean")) return 'b';
    if (!strcmp(name, "string")) return 's';
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s FMU_DIR [--identifier ID] [--guid GUID] [--name NAME] [--logging] [--keep-going] "
                        "CALL...\n(see the comment at the top of c_host.c)\n", argv[0]);
        return 2;
    }
    char fmu_dir[PATH_MAX];
    if (!realpath(argv[1], fmu_dir)) return fail("no such FMU folder", argv[1]);
    char *identifier = NULL, *guid = NULL;
    const char *name = "c_host";
    int logging = 0, keep_going = 0, i = 2;
    for (; i < argc && !strncmp(argv[i], "--", 2); i++) {
        if (!strcmp(argv[i], "--logging")) logging = 1;
        else if (!strcmp(argv[i], "--keep-going")) keep_going = 1;
        else if (i + 1 < argc && !strcmp(argv[i], "--identifier")) identifier = argv[++i];
        else if (i + 1 < argc && !strcmp(argv[i], "--guid")) guid = argv[++i];
        else if (i + 1 < argc && !strcmp(argv[i], "--name")) name = argv[++i];
        else return fail("unknown option", argv[i]);
    }
    char path[PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/modelDescription.xml", fmu_dir);
    char *xml = read_file(path);
    if (!identifier && (!xml || !(identifier = attribute(xml, "CoSimulation", "modelIdentifier"))))
        return fail("no CoSimulation modelIdentifier in", path);
    if (!guid && (!xml || !(guid = attribute(xml, "fmiModelDescription", "guid")))) return fail("no guid in", path);

    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", fmu_dir, identifier);
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) return fail("dlopen failed", dlerror());
#define LOAD(field, symbol)                                                   \
    if (!(*(void **)(&api.field) = dlsym(library, symbol))) return fail(path, "lacks " symbol)
    LOAD(Instantiate, "fmi2Instantiate");
    LOAD(FreeInstance, "fmi2FreeInstance");
    LOAD(SetupExperiment, "fmi2SetupExperiment");
    LOAD(EnterInitializationMode, "fmi2EnterInitializationMode");
    LOAD(ExitInitializationMode, "fmi2ExitInitializationMode");
    LOAD(Terminate, "fmi2Terminate");
    LOAD(Reset, "fmi2Reset");
    LOAD(DoStep, "fmi2DoStep");
    LOAD(GetReal, "fmi2GetReal");
    LOAD(GetInteger, "fmi2GetInteger");
    LOAD(GetBoolean, "fmi2GetBoolean");
    LOAD(GetString, "fmi2GetString");
    LOAD(SetReal, "fmi2SetReal");
    LOAD(SetInteger, "fmi2SetInteger");
    LOAD(SetBoolean, "fmi2SetBoolean");
    LOAD(SetString, "fmi2SetString");
    LOAD(GetFMUstate, "fmi2GetFMUstate");
    LOAD(SetFMUstate, "fmi2SetFMUstate");
    LOAD(FreeFMUstate, "fmi2FreeFMUstate");
    LOAD(SerializedFMUstateSize, "fmi2SerializedFMUstateSize");
    LOAD(SerializeFMUstate, "fmi2SerializeFMUstate");
    LOAD(DeSerializeFMUstate, "fmi2DeSerializeFMUstate");

    char resources[PATH_MAX + 16], uri[3 * sizeof resources + 8];
    snprintf(resources, sizeof resources, "%s/resources", fmu_dir);
    file_uri(resources, uri, sizeof uri);
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

    int failed = 0;
    for (; i < argc; i++) {
        const char *call = argv[i], *eq = strchr(call, '=');
        const char *arg = eq ? eq + 1 : NULL;
        size_t verb_length = eq ? (size_t)(eq - call) : strlen(call);
        char verb[64];
        snprintf(verb, sizeof verb, "%.*s", (int)(verb_length < sizeof verb ? verb_length : sizeof verb - 1), call);
        int status = fmi2OK;
        const char *fmi_call = verb;
        if (!strcmp(verb, "instantiate")) {
            fmi_call = "fmi2Instantiate";
            component = api.Instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False,
                                        logging ? fmi2True : fmi2False);
            if (!component) status = fmi2Error;
        } else if (!strcmp(verb, "setup")) {
            fmi_call = "fmi2SetupExperiment";
            start_time = arg ? strtod(arg, NULL) : 0.0;
            steps_taken = 0;
            status = api.SetupExperiment(component, fmi2False, 0.0, start_time, fmi2False, 0.0);
        } else if (!strcmp(verb, "enter")) {
            fmi_call = "fmi2EnterInitializationMode";
            status = api.EnterInitializationMode(component);
        } else if (!strcmp(verb, "exit")) {
            fmi_call = "fmi2ExitInitializationMode";
            status = api.ExitInitializationMode(component);
        } else if (!strcmp(verb, "terminate")) {
            fmi_call = "fmi2Terminate";
            status = api.Terminate(component);
        } else if (!strcmp(verb, "reset")) {
            fmi_call = "fmi2Reset";
            status = api.Reset(component);
            steps_taken = 0;
        } else if (!strcmp(verb, "free")) {
            api.FreeInstance(component);
            component = NULL;
        } else if (!strcmp(verb, "step-size") && arg) {
            step_size = strtod(arg, NULL);
        } else if (!strcmp(verb, "step") && arg) {
            fmi_call = "fmi2DoStep";
            for (long n = strtol(arg, NULL, 10); n > 0 && status <= fmi2Warning; n--) {
                status = api.DoStep(component, start_time + (double)steps_taken * step_size, step_size, fmi2True);
                if (status <= fmi2Warning) steps_taken++;
                if (status <= fmi2Warning && n_columns) {
                    int got = print_row();
                    if (got > status) { status = got; fmi_call = "an fmi2Get call"; }
                }
            }
        } else if (!strcmp(verb, "getenv") && arg) {
            const char *value = getenv(arg);
            if (value) fprintf(stderr, "c_host: %s=%s\n", arg, value);
            else fprintf(stderr, "c_host: %s unset\n", arg);
        } else if ((!strcmp(verb, "save-state") || !strcmp(verb, "load-state")) && arg) {
            status = verb[0] == 's' ? save_state(arg, &fmi_call) : load_state(arg, &fmi_call);
            if (status < 0) return fail("cannot read or write the state file", arg);
        } else if (!strcmp(verb, "row")) {
            fmi_call = "an fmi2Get call";
            status = print_row();
        } else if (!strncmp(verb, "watch-", 6) && type_of(verb + 6) && arg) {
            if (!watch(type_of(verb + 6), arg)) return fail("bad value references in", call);
        } else if (!strncmp(verb, "set-", 4) && type_of(verb + 4) && arg) {
            fmi_call = "an fmi2Set call";
            status = set_values(type_of(verb + 4), arg);
            if (status < 0) return fail("bad VR:VALUE list in", call);
        } else {
            return fail("unknown call", call);
        }
        if (status > fmi2Warning) {
            failed = 1;
            fprintf(stderr, "c_host: %s (%s) returned %s\n", fmi_call, call,
                    !strcmp(verb, "instantiate") ? "NULL" : status_name((fmi2Status)status));
            if (!keep_going) break;
        }
    }
    dlclose(library);
    free(xml);
    return failed;
}
