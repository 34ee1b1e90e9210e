// Shared by the libFuzzer targets: a private scratch directory for the input
// file (the loaders take paths), and the rule that bad input may only ever
// throw canopy::InputError.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <typeinfo>

#include <unistd.h>

#include "scene/scene.h"

namespace canopy::fuzz {

// A 0700 directory of this process's own under $TMPDIR (or /tmp). libFuzzer
// leaves by _Exit, so nothing removes it: tools/fuzz.sh points TMPDIR at its
// scratch folder and removes that.
inline const std::filesystem::path& scratch_dir() {
    static const std::filesystem::path dir = [] {
        const char* tmp = std::getenv("TMPDIR");
        std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/canopy_fuzz_XXXXXX";
        if (!mkdtemp(templ.data())) {
            std::perror("canopy fuzz: mkdtemp");
            std::abort();
        }
        return std::filesystem::path(templ);
    }();
    return dir;
}

inline void write_file(const std::filesystem::path& path, const uint8_t* data, size_t size) {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f || (size && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
        std::perror("canopy fuzz: writing the input file");
        std::abort();
    }
}

[[noreturn]] inline void bug(const char* what, const std::string& detail) {
    std::fprintf(stderr, "\ncanopy fuzz: BUG: %s: %s\n", what, detail.c_str());
    std::fflush(stderr);
    std::abort();
}

// Runs `f`; an InputError is the expected answer to bad input, anything else
// thrown is a bug (abort, so libFuzzer keeps the input).
// The message must name the file (start with `path`) and be one line.
template <class F>
bool expect_ok_or_input_error(const char* call, const std::string& path, F&& f) {
    try {
        f();
        return true;
    } catch (const InputError& e) {
        const std::string msg = e.what();
        if (msg.compare(0, path.size(), path) != 0) bug(call, "InputError does not name the file: " + msg);
        if (msg.find('\n') != std::string::npos) bug(call, "InputError message is not one line: " + msg);
        return false;
    } catch (const std::exception& e) {
        bug(call, std::string("threw ") + typeid(e).name() + " (not InputError): " + e.what());
    } catch (...) {
        bug(call, "threw something that is not a std::exception");
    }
}

}  // namespace canopy::fuzz
