// TAI nanoseconds since 2000-01-01T12:00:00 TAI (ICD section 4) to ISO-8601 UTC text.
#pragma once

#include <cstdint>
#include <string>

namespace aosat::products {

// UTC = TAI - tai_minus_utc_s (37 s for every date the mission flies, ICD section 4; the value
// comes from configuration). Returns e.g. "2027-03-14T10:15:02.250000000Z".
std::string tai_ns_to_utc_iso(std::int64_t t_tai_ns, std::int64_t tai_minus_utc_s);

// Inverse of the above for "YYYY-MM-DDTHH:MM:SS[.fff...][Z]"; throws std::invalid_argument
// naming the text when it does not parse.
std::int64_t utc_iso_to_tai_ns(const std::string& utc, std::int64_t tai_minus_utc_s);

}  // namespace aosat::products
