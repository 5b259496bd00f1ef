// Bare-metal start-up for the MPS2-AN386 (Cortex-M4F): vector table, reset handler that copies
// .data, clears .bss and enables the FPU, and ARM semihosting for output and exit status
// (QEMU: -semihosting-config enable=on). No C library start-up code is used.
#include <cstdint>

#include "board.hpp"

extern "C" {
extern std::uint32_t __data_load, __data_start, __data_end, __bss_start, __bss_end, __stack_top;
using InitFn = void (*)();
extern InitFn __init_array_start[], __init_array_end[];
int firmware_main();
[[noreturn]] void reset_handler();
void systick_handler();
}

namespace {

int semihost_call(int op, const void* arg) {
  register int r0 asm("r0") = op;
  register const void* r1 asm("r1") = arg;
  asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

[[noreturn]] void default_handler() {
  board::exit(99);
}

}  // namespace

namespace board {

void write(const char* text) { semihost_call(0x04, text); }  // SYS_WRITE0

void write_hex(std::uint32_t bits) {
  char line[10];
  for (int i = 0; i < 8; ++i) line[i] = "0123456789abcdef"[(bits >> (28 - 4 * i)) & 0xFu];
  line[8] = '\n';
  line[9] = '\0';
  write(line);
}

[[noreturn]] void exit(int status) {
  // SYS_EXIT_EXTENDED: reason ADP_Stopped_ApplicationExit with an exit status.
  const std::uint32_t block[2] = {0x20026u, static_cast<std::uint32_t>(status)};
  for (;;) semihost_call(0x20, block);
}

void start_systick(std::uint32_t ticks_per_interrupt) {
  auto* const syst = reinterpret_cast<volatile std::uint32_t*>(0xE000E010);
  syst[1] = ticks_per_interrupt - 1;  // SYST_RVR
  syst[2] = 0;                        // SYST_CVR
  syst[0] = 0x7;                      // CLKSOURCE = core, TICKINT, ENABLE
}

void stop_systick() { *reinterpret_cast<volatile std::uint32_t*>(0xE000E010) = 0; }

}  // namespace board

// A failed Result access or assertion ends the program with status 134, as on a host; libc's
// abort would pull in signal handling, which allocates.
extern "C" [[noreturn]] void abort() { board::exit(134); }

extern "C" [[noreturn]] void reset_handler() {
  for (auto *src = &__data_load, *dst = &__data_start; dst < &__data_end;) *dst++ = *src++;
  for (auto* dst = &__bss_start; dst < &__bss_end;) *dst++ = 0;
  *reinterpret_cast<volatile std::uint32_t*>(0xE000ED88) |= 0xFu << 20;  // CPACR: CP10/CP11 full access
  asm volatile("dsb\n\tisb" ::: "memory");
  for (InitFn* fn = __init_array_start; fn < __init_array_end; ++fn) (*fn)();
  board::exit(firmware_main());
}

__attribute__((section(".vectors"), used)) void (*const vector_table[16])() = {
    reinterpret_cast<void (*)()>(&__stack_top),  // initial stack pointer
    reset_handler,
    default_handler,  // NMI
    default_handler,  // HardFault
    default_handler,  // MemManage
    default_handler,  // BusFault
    default_handler,  // UsageFault
    nullptr, nullptr, nullptr, nullptr,
    default_handler,  // SVCall
    default_handler,  // DebugMonitor
    nullptr,
    default_handler,  // PendSV
    systick_handler,  // SysTick: the control loop
};
