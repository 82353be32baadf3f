/* Wine 8 (Debian 12's wine64) has no bcryptprimitives.dll, which Windows has had since
 * Windows 8 and from which Rust's standard library imports ProcessPrng. For the Wine
 * tests only, this stand-in provides ProcessPrng through advapi32's RtlGenRandom
 * (SystemFunction036). It is placed beside the test master, never in an FMU. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length) {
    while (length > 0) {
        ULONG chunk = length > 0x10000000 ? 0x10000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk)) return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
