#include "verify/verify.h"

#include <cstdarg>
#include <cstdio>

#include "verify/case_support.h"

#include <chrono>
#include <stdexcept>

namespace canopy::verify {

std::string strprintf(const char* format, ...) {
    char buf[1024];
    va_list args;
    va_start(args, format);
    std::vsnprintf(buf, sizeof buf, format, args);
    va_end(args);
    return buf;
}

const std::vector<HardCase>& hard_cases() {
    static const std::vector<HardCase> cases = [] {
        std::vector<HardCase> all = geometry_cases();
        for (HardCase& c : secondary_cases()) all.push_back(std::move(c));
        return all;
    }();
    return cases;
}

std::vector<SuiteRow> run_suite(const std::vector<TracerFactory*>& tracers, const std::vector<TracerFactory*>& references,
                                const std::vector<std::string>& ids, const Options& options,
                                const std::function<void(const SuiteRow&)>& on_row) {
    std::vector<const HardCase*> chosen;
    for (const std::string& id : ids) {
        const HardCase* found = nullptr;
        for (const HardCase& c : hard_cases())
            if (c.id == id) found = &c;
        if (!found) {
            std::string known;
            for (const HardCase& c : hard_cases()) known += (known.empty() ? "" : ", ") + c.id;
            throw std::invalid_argument("unknown case '" + id + "' (cases: " + known + ")");
        }
        chosen.push_back(found);
    }
    if (ids.empty())
        for (const HardCase& c : hard_cases()) chosen.push_back(&c);
    std::vector<SuiteRow> rows;
    for (const HardCase* c : chosen) {
        auto run = [&](TracerFactory* f, bool reference) {
            const auto start = std::chrono::steady_clock::now();
            SuiteRow row;
            row.tracer = f->name();
            row.hard_case = c;
            row.report = c->run(*f, options);
            row.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            row.reference = reference;
            if (on_row) on_row(row);
            rows.push_back(std::move(row));
        };
        for (TracerFactory* f : tracers) run(f, false);
        for (TracerFactory* f : references) run(f, true);
    }
    return rows;
}

}  // namespace canopy::verify
