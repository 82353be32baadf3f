/* A small FMI 2.0 co-simulation master in C, for the cross-platform tests: the same source
 * is compiled for Linux (dlopen) and for Windows with mingw-w64 (LoadLibrary, run under
 * Wine), so that the two binaries of an FMU can be compared output for output, and an FMU
 * state serialized by one restored by the other.
 *
 *   master LIBRARY GUID STOP STEP [set:VR=VALUE,...] [ramp:VR=RATE,...] [out:VR,...]
 *          [save:FILE@STEPS] [load:FILE]
 *
 * set:  Real start values, set in initialization mode;
 * ramp: inputs that follow VALUE = RATE*t, with their input derivative, set every step;
 * out:  Real outputs printed at every communication point, "t,v1,v2,..." with %.17g;
 * save: after STEPS steps, the serialized FMU state is written to FILE;
 * load: right after initialization, the FMU state in FILE is restored and the run goes on
 *       from its time;
 * me:N@NX: the FMU as model exchange with NX continuous states (the model description
 *       says how many), integrated by classical RK4 with N steps per communication
 *       step (the ramps set at every stage's time); where one of its 4 event
 *       indicators changed sign over a step, an event iteration follows it.
 * Exit status 0 when every call returned fmi2OK. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define LOAD(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#define LOAD(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

/* The FMI 2.0 types of fmi2TypesPlatform.h and fmi2FunctionTypes.h that this master uses. */
typedef void *fmi2Component;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Byte;
typedef const char *fmi2String;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                     fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Simple)(fmi2Component);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetInputDerivatives)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *,
                                          const fmi2Real *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*StateSize)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*Serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*Deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);
typedef fmi2Status (*RealStatus)(fmi2Component, int, fmi2Real *);
typedef void (*FreeInstance)(fmi2Component);
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;
typedef fmi2Status (*NewDiscreteStates)(fmi2Component, fmi2EventInfo *);
typedef fmi2Status (*SetTime)(fmi2Component, fmi2Real);
typedef fmi2Status (*SetStates)(fmi2Component, const fmi2Real *, size_t);
typedef fmi2Status (*GetArray)(fmi2Component, fmi2Real *, size_t);

static void logger(void *env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s %d %s] %s\n", name, status, category, message);
}

#define MAX 256
static fmi2ValueReference set_vr[MAX], ramp_vr[MAX], out_vr[MAX];
static fmi2Real set_value[MAX], ramp_rate[MAX];
static size_t n_set, n_ramp, n_out;

/* "VR=VALUE,VR=VALUE" or "VR,VR" into the arrays. */
static size_t parse_list(const char *text, fmi2ValueReference *vrs, fmi2Real *values) {
    size_t n = 0;
    const char *p = text;
    while (*p && n < MAX) {
        char *end;
        vrs[n] = (fmi2ValueReference)strtoul(p, &end, 10);
        p = end;
        if (values && *p == '=') {
            values[n] = strtod(p + 1, &end);
            p = end;
        }
        n++;
        if (*p == ',') p++;
    }
    return n;
}

static int failed = 0;

/* Model exchange: the FMU's functions, its state vector and its event indicators. */
#define NX 16
#define NZ 8
static SetTime me_set_time;
static SetStates me_set_states;
static GetArray me_derivatives, me_states, me_indicators;
static SetReal me_set_real;
static size_t nx, nz;

/* The ramps at time t. */
static fmi2Status set_ramps(fmi2Component c, double t) {
    for (size_t i = 0; i < n_ramp; i++) {
        fmi2Real value = ramp_rate[i] * t;
        fmi2Status s = me_set_real(c, &ramp_vr[i], 1, &value);
        if (s) return s;
    }
    return 0;
}

/* dx/dt at (t, x). */
static fmi2Status derivative(fmi2Component c, double t, const fmi2Real *x, fmi2Real *dx) {
    fmi2Status s = me_set_time(c, t);
    if (!s) s = set_ramps(c, t);
    if (!s) s = me_set_states(c, x, nx);
    if (!s) s = me_derivatives(c, dx, nx);
    return s;
}

/* One classical RK4 step of length h from t. */
static fmi2Status rk4(fmi2Component c, double t, double h, fmi2Real *x) {
    fmi2Real k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    fmi2Status s = derivative(c, t, x, k1);
    for (size_t i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k1[i];
    if (!s) s = derivative(c, t + 0.5 * h, y, k2);
    for (size_t i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k2[i];
    if (!s) s = derivative(c, t + 0.5 * h, y, k3);
    for (size_t i = 0; i < nx; i++) y[i] = x[i] + h * k3[i];
    if (!s) s = derivative(c, t + h, y, k4);
    for (size_t i = 0; i < nx; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    if (!s) s = me_set_time(c, t + h);
    if (!s) s = set_ramps(c, t + h);
    if (!s) s = me_set_states(c, x, nx);
    return s;
}
#define CHECK(call)                                                         \
    do {                                                                    \
        fmi2Status s_ = (call);                                             \
        if (s_ != 0) {                                                      \
            fprintf(stderr, "%s returned %d (line %d)\n", #call, s_, __LINE__); \
            failed = 1;                                                     \
            return 2;                                                       \
        }                                                                   \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: master LIBRARY GUID STOP STEP [set:..] [ramp:..] [out:..] [save:FILE@N] [load:FILE]\n");
        return 1;
    }
    const char *guid = argv[2];
    double stop = strtod(argv[3], NULL), h = strtod(argv[4], NULL);
    const char *save_file = NULL, *load_file = NULL;
    long save_at = -1, me_steps = 0;
    for (int i = 5; i < argc; i++) {
        if (!strncmp(argv[i], "set:", 4)) n_set = parse_list(argv[i] + 4, set_vr, set_value);
        else if (!strncmp(argv[i], "ramp:", 5)) n_ramp = parse_list(argv[i] + 5, ramp_vr, ramp_rate);
        else if (!strncmp(argv[i], "out:", 4)) n_out = parse_list(argv[i] + 4, out_vr, NULL);
        else if (!strncmp(argv[i], "save:", 5)) {
            static char path[1024];
            strncpy(path, argv[i] + 5, sizeof path - 1);
            char *at = strrchr(path, '@');
            if (!at) return 1;
            *at = 0;
            save_file = path;
            save_at = strtol(at + 1, NULL, 10);
        } else if (!strncmp(argv[i], "load:", 5)) load_file = argv[i] + 5;
        else if (!strncmp(argv[i], "me:", 3)) {
            char *at;
            me_steps = strtol(argv[i] + 3, &at, 10);
            if (*at != '@') return 1;
            nx = (size_t)strtoul(at + 1, NULL, 10);
        }
    }
    void *lib = LOAD(argv[1]);
    if (!lib) {
        fprintf(stderr, "cannot load %s\n", argv[1]);
        return 1;
    }
#define F(type, name) type name = (type)SYMBOL(lib, #name); if (!name) { fprintf(stderr, "no %s\n", #name); return 1; }
    F(Instantiate, fmi2Instantiate)
    F(SetupExperiment, fmi2SetupExperiment)
    F(Simple, fmi2EnterInitializationMode)
    F(Simple, fmi2ExitInitializationMode)
    F(Simple, fmi2Terminate)
    F(SetReal, fmi2SetReal)
    F(GetReal, fmi2GetReal)
    F(SetInputDerivatives, fmi2SetRealInputDerivatives)
    F(DoStep, fmi2DoStep)
    F(GetState, fmi2GetFMUstate)
    F(SetState, fmi2SetFMUstate)
    F(StateSize, fmi2SerializedFMUstateSize)
    F(Serialize, fmi2SerializeFMUstate)
    F(Deserialize, fmi2DeSerializeFMUstate)
    F(RealStatus, fmi2GetRealStatus)
    F(FreeInstance, fmi2FreeInstance)
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    int me = me_steps > 0;
    fmi2Component c = fmi2Instantiate("master", me ? 0 /* fmi2ModelExchange */ : 1 /* fmi2CoSimulation */, guid, "",
                                      &callbacks, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 1;
    }
    CHECK(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    if (n_set) CHECK(fmi2SetReal(c, set_vr, n_set, set_value));
    CHECK(fmi2ExitInitializationMode(c));
    fmi2Real x[NX], z[NZ], z_before[NZ];
    fmi2EventInfo info;
    /* The model-exchange functions only for model exchange: a co-simulation-only FMU need not have them. */
    NewDiscreteStates fmi2NewDiscreteStates = NULL;
    Simple fmi2EnterEventMode = NULL, fmi2EnterContinuousTimeMode = NULL;
    if (me) {
        fmi2NewDiscreteStates = (NewDiscreteStates)SYMBOL(lib, "fmi2NewDiscreteStates");
        fmi2EnterEventMode = (Simple)SYMBOL(lib, "fmi2EnterEventMode");
        fmi2EnterContinuousTimeMode = (Simple)SYMBOL(lib, "fmi2EnterContinuousTimeMode");
        if (!fmi2NewDiscreteStates || !fmi2EnterEventMode || !fmi2EnterContinuousTimeMode) return 1;
        F(SetTime, fmi2SetTime)
        F(SetStates, fmi2SetContinuousStates)
        F(GetArray, fmi2GetDerivatives)
        F(GetArray, fmi2GetContinuousStates)
        F(GetArray, fmi2GetEventIndicators)
        me_set_time = fmi2SetTime;
        me_set_states = fmi2SetContinuousStates;
        me_derivatives = fmi2GetDerivatives;
        me_states = fmi2GetContinuousStates;
        me_indicators = fmi2GetEventIndicators;
        me_set_real = fmi2SetReal;
        nz = 4;
        if (nx == 0 || nx > NX || load_file || save_file) return 1;
        CHECK(fmi2NewDiscreteStates(c, &info));
        CHECK(fmi2EnterContinuousTimeMode(c));
        CHECK(fmi2GetContinuousStates(c, x, nx));
        CHECK(fmi2GetEventIndicators(c, z_before, nz));
    }
    long first = 0;
    if (load_file) {
        FILE *f = fopen(load_file, "rb");
        if (!f) return 1;
        static fmi2Byte bytes[1 << 16];
        size_t size = fread(bytes, 1, sizeof bytes, f);
        fclose(f);
        fmi2FMUstate state = NULL;
        CHECK(fmi2DeSerializeFMUstate(c, bytes, size, &state));
        CHECK(fmi2SetFMUstate(c, state));
        fmi2Real t;
        CHECK(fmi2GetRealStatus(c, 2 /* fmi2LastSuccessfulTime */, &t));
        first = (long)(t / h + 0.5);
    }
    long steps = (long)(stop / h + 0.5);
    fmi2Real values[MAX];
    for (long k = first; k <= steps; k++) {
        double t = k * h;
        for (size_t i = 0; i < n_ramp; i++) {
            fmi2Real value = ramp_rate[i] * t;
            fmi2Integer order = 1;
            CHECK(fmi2SetReal(c, &ramp_vr[i], 1, &value));
            if (!me) CHECK(fmi2SetRealInputDerivatives(c, &ramp_vr[i], 1, &order, &ramp_rate[i]));
        }
        if (n_out) CHECK(fmi2GetReal(c, out_vr, n_out, values));
        printf("%.17g", t);
        for (size_t i = 0; i < n_out; i++) printf(",%.17g", values[i]);
        printf("\n");
        if (save_file && k == save_at) {
            fmi2FMUstate state = NULL;
            size_t size = 0;
            CHECK(fmi2GetFMUstate(c, &state));
            CHECK(fmi2SerializedFMUstateSize(c, state, &size));
            fmi2Byte *bytes = malloc(size);
            CHECK(fmi2SerializeFMUstate(c, state, bytes, size));
            FILE *f = fopen(save_file, "wb");
            if (!f || fwrite(bytes, 1, size, f) != size) return 1;
            fclose(f);
            free(bytes);
        }
        if (k < steps && !me) CHECK(fmi2DoStep(c, t, h, 1));
        for (long j = 0; k < steps && me && j < me_steps; j++) {
            double hs = h / me_steps;
            CHECK(rk4(c, t + j * hs, hs, x));
            CHECK(me_indicators(c, z, nz));
            int crossed = 0;
            for (size_t i = 0; i < nz; i++) crossed |= (z[i] > 0) != (z_before[i] > 0);
            if (crossed) {
                CHECK(fmi2EnterEventMode(c));
                CHECK(fmi2NewDiscreteStates(c, &info));
                CHECK(fmi2EnterContinuousTimeMode(c));
            }
            memcpy(z_before, z, sizeof z);
        }
    }
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    return failed;
}
