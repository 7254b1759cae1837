#!/usr/bin/env bash
# tests/install/run.sh [BUILD_DIR] -- libreact as an installed library:
#
#   - libreact.so exports exactly the functions model/core/react.h declares RG_API
#     (plus the ABI guard's variable and the symbol version node), and its
#     SONAME is libreact.so.MAJOR;
#   - libreact (core, nn, infer) stands alone: the .so needs none of libpng,
#     nettle, libmicrohttpd, and a program of the public API links against
#     libreact.a or .so with only cJSON and OpenBLAS (no libreact-train,
#     libreact-proto);
#   - `make install DESTDIR=... PREFIX=...` stages every file, and the
#     embedding example (clients/c/embed.c) builds against the staged
#     libreact.pc with pkg-config, dynamically and statically, and runs on a
#     shipped model;
#   - `make install PREFIX=...` works the same without DESTDIR, the installed
#     programs answer --version with the header's RG_VERSION (and the kernels);
#   - a program built for the other rg_real (-DRG_DOUBLE) does not link;
#   - `make uninstall` leaves no file and none of the project's directories.
#
# Prints "ok   NAME" / "FAIL NAME" per check and "N passed, M failed" last,
# the line tests/run counts.  Needs a built tree (make all).
set -u
cd "$(dirname "$0")/../.."
B=${1:-build}
CC=${CC:-cc}
PKG_CONFIG=${PKG_CONFIG:-pkg-config}
passed=0
failed=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

check() { # $1: name, rest: a command that must succeed
    local name=$1 out
    shift
    out=$("$@" 2>&1)
    if [ $? -eq 0 ]; then
        passed=$((passed + 1))
        echo "ok   $name"
    else
        failed=$((failed + 1))
        echo "FAIL $name"
        printf '%s\n' "$out" | tail -20 | sed 's/^/     /'
    fi
}

part() { sed -n "s/^#define RG_VERSION_$1 \([0-9][0-9]*\)$/\1/p" model/core/react.h; }
major=$(part MAJOR)
version=$major.$(part MINOR).$(part PATCH)
so=$B/libreact.so.$version

# ---- the shared library's interface ------------------------------------------

# The RG_API declarations of react.h: a declaration may span lines, so join
# the file and take the name before the first "(" after each RG_API.
declared() {
    tr '\n' ' ' <model/core/react.h | grep -oE 'RG_API [^;(]*\(' | grep -oE 'rg_[a-z0-9_]+ *\($' |
        tr -d ' (' | sort -u
}
exported() { nm -D --defined-only "$so" | awk '{print $3}' | sed 's/@.*//' | sort -u; }

symbols_are_the_api() {
    local want got
    want=$( (declared; echo rg_abi_real_float; echo "LIBREACT_$major") | sort -u)
    got=$(exported)
    echo "exported: $(echo "$got" | wc -l) symbols"
    [ -n "$want" ] && [ "$want" = "$got" ] || { diff <(echo "$want") <(echo "$got"); return 1; }
}
check "libreact.so exports exactly react.h's RG_API functions" symbols_are_the_api
echo "     $(exported | wc -l) exported symbols: $(exported | tr '\n' ' ')"

soname_is_major() {
    readelf -d "$so" | grep -q "(SONAME).*\[libreact.so.$major\]" &&
        [ "$(readlink "$B/libreact.so.$major")" = "libreact.so.$version" ] &&
        [ "$(readlink "$B/libreact.so")" = "libreact.so.$major" ] &&
        grep -q "^LIBREACT_$major {" model/libreact.map
}
check "SONAME libreact.so.$major, links, version node LIBREACT_$major" soname_is_major

resolves() { ! ldd -r "$so" 2>&1 | grep -i "undefined symbol"; }
check "libreact.so resolves every symbol it uses (ldd -r)" resolves

# ---- libreact alone: inference without training, loaders, codecs -------------

# What the .so asks the loader for (NEEDED) and what it and libreact.a leave
# undefined: nothing of libpng, nettle or libmicrohttpd, and nothing that
# libreact-train.a or libreact-proto.a define (the archive needs neither).
syms() { nm "$@" 2>/dev/null | awk 'NF >= 2 {print $NF}' | sort -u; }
no_foreign_deps() {
    local needed undef others
    needed=$(readelf -d "$so" | grep NEEDED)
    echo "$needed"
    ! grep -Ei 'png|nettle|microhttpd' <<<"$needed" || return 1
    undef=$( (syms -D --undefined-only "$so"
        comm -23 <(syms --undefined-only "$B/libreact.a") <(syms --defined-only "$B/libreact.a")) |
        sort -u)
    ! grep -E '^(png_|nettle_|MHD_)' <<<"$undef" || return 1
    others=$(syms --defined-only "$B/libreact-train.a" "$B/libreact-proto.a")
    [ -n "$others" ] || { echo "no symbols in libreact-train.a, libreact-proto.a"; return 1; }
    ! comm -12 <(echo "$undef") <(echo "$others") | grep .
}
check "libreact.so needs no libpng, nettle, libmicrohttpd (readelf, nm)" no_foreign_deps

# clients/c/embed.c uses only react.h: it links against libreact alone, with
# the flags of libreact's own dependencies and no -lpng, -lnettle,
# -lmicrohttpd, no libreact-train.a or libreact-proto.a.
alone_flags() { "$PKG_CONFIG" --libs libcjson openblas 2>/dev/null || echo -lcjson -lopenblas; }
embed_alone() {
    # shellcheck disable=SC2046
    "$CC" -std=c11 -Wall -Wextra -Werror -Imodel/core clients/c/embed.c "$B/libreact.a"         $(alone_flags) -lm -lpthread -o "$tmp/embed-alone" || return 1
    ! ldd "$tmp/embed-alone" | grep -Ei 'png|nettle|microhttpd' || return 1
    "$tmp/embed-alone" model/weights/hh8-online.safetensors 2 7 | tail -1 | grep -qx ok || return 1
    # shellcheck disable=SC2046
    "$CC" -std=c11 -Wall -Wextra -Werror -Imodel/core clients/c/embed.c -L"$B" -lreact         -Wl,-rpath,"$(cd "$B" && pwd)" -o "$tmp/embed-alone-so" || return 1
    ! ldd "$tmp/embed-alone-so" | grep -Ei 'png|nettle|microhttpd' || return 1
    "$tmp/embed-alone-so" model/weights/hh8-online.safetensors 2 7 | tail -1 | grep -qx ok
}
check "embed.c links against libreact alone (.a and .so), no -lpng -lnettle -lmicrohttpd" embed_alone

# ---- the header on its own ---------------------------------------------------

header_alone() {
    printf '#include "react.h"\nint main(void) { return rg_real_size() == sizeof(rg_real) ? 0 : 1; }\n' \
        >"$tmp/h.c"
    "$CC" -std=c11 -pedantic -Wall -Wextra -Werror -Imodel/core -c "$tmp/h.c" -o "$tmp/h.o" || return 1
    if command -v c++ >/dev/null; then
        c++ -std=c++11 -pedantic -Wall -Wextra -Werror -Imodel/core -x c++ -c "$tmp/h.c" -o "$tmp/hpp.o"
    fi
}
check "react.h compiles alone (C11 -pedantic, and C++)" header_alone

# ---- staged install (DESTDIR) ------------------------------------------------

stage=$tmp/stage
pfx=/opt/reactd
installed_files() { # $1: root
    (cd "$1" && find . \( -type f -o -type l \) | sed 's|^\./||' | sort)
}
expect_files() { # $1: the prefix as a path without its leading /
    local p=$1 f
    {
        for f in bin/reactgan bin/reactd include/libreact/react.h lib/libreact.a \
            "lib/libreact.so.$version" "lib/libreact.so.$major" lib/libreact.so \
            lib/pkgconfig/libreact.pc; do echo "$p/$f"; done
        for f in model/weights/*.safetensors model/weights/*.log; do
            [ -e "$f" ] && echo "$p/share/reactd/models/$(basename "$f")"
        done
    } | sed 's|^/||' | sort
}

stage_install() {
    make -s --no-print-directory B="$B" DESTDIR="$stage" PREFIX="$pfx" install >"$tmp/install.log" 2>&1 ||
        { cat "$tmp/install.log"; return 1; }
    diff <(expect_files "${pfx#/}") <(installed_files "$stage")
}
check "make install DESTDIR=STAGE PREFIX=$pfx installs every file" stage_install

# pkg-config reads the staged .pc; PKG_CONFIG_SYSROOT_DIR puts the stage in
# front of the paths it prints, as a packager's build would.
spc() { PKG_CONFIG_PATH="$stage$pfx/lib/pkgconfig" PKG_CONFIG_SYSROOT_DIR="$stage" "$PKG_CONFIG" "$@"; }
model=$stage$pfx/share/reactd/models/hh8-online.safetensors

pc_fields() {
    [ "$(spc --modversion libreact)" = "$version" ] &&
        spc --cflags libreact | grep -q -- "-I$stage$pfx/include/libreact" &&
        spc --libs libreact | grep -q -- "-L$stage$pfx/lib -lreact" &&
        spc --static --libs libreact | grep -q -- "-lopenblas" &&
        ! spc --static --libs libreact | grep -Eq -- "-l(nettle|png|microhttpd)"
}
check "libreact.pc: version $version, include and lib paths, static deps" pc_fields

embed_dynamic() {
    # shellcheck disable=SC2046
    "$CC" -std=c11 -Wall -Wextra -Werror clients/c/embed.c $(spc --cflags libreact) \
        $(spc --libs libreact) -o "$tmp/embed-dyn" || return 1
    LD_LIBRARY_PATH=$stage$pfx/lib ldd "$tmp/embed-dyn" | grep -q "libreact.so.$major => $stage$pfx/lib/" ||
        return 1
    LD_LIBRARY_PATH=$stage$pfx/lib "$tmp/embed-dyn" "$model" 2 7 >"$tmp/embed.out" || return 1
    tail -1 "$tmp/embed.out" | grep -qx ok && grep -q "^libreact $version$" "$tmp/embed.out"
}
check "embed.c against the staged .pc, shared libreact, runs on hh8-online" embed_dynamic

embed_static() {
    # -l:libreact.a picks the archive where -lreact would take the .so
    # shellcheck disable=SC2046
    "$CC" -std=c11 -Wall -Wextra -Werror clients/c/embed.c $(spc --cflags libreact) \
        $(spc --static --libs libreact | sed 's/-lreact\b/-l:libreact.a/') -o "$tmp/embed-static" ||
        return 1
    ! ldd "$tmp/embed-static" | grep -q libreact || return 1
    "$tmp/embed-static" "$model" 2 7 | tail -1 | grep -qx ok
}
check "embed.c against the staged .pc, static libreact.a (--static)" embed_static

wrong_real_does_not_link() {
    # shellcheck disable=SC2046
    if "$CC" -std=c11 -DRG_DOUBLE clients/c/embed.c $(spc --cflags libreact) $(spc --libs libreact) \
        -o "$tmp/embed-f64" >"$tmp/f64.log" 2>&1; then
        echo "a -DRG_DOUBLE program linked against the float libreact"
        return 1
    fi
    grep -q "rg_abi_real_double" "$tmp/f64.log" || { cat "$tmp/f64.log"; return 1; }
}
check "a -DRG_DOUBLE program fails to link the float library (rg_abi_real_double)" \
    wrong_real_does_not_link

stage_uninstall() {
    make -s --no-print-directory B="$B" DESTDIR="$stage" PREFIX="$pfx" uninstall || return 1
    local left
    left=$(installed_files "$stage"; cd "$stage$pfx" && find . -type d -name '*react*')
    [ -z "$left" ] || { echo "left behind: $left"; return 1; }
}
check "make uninstall DESTDIR=STAGE leaves no file, no reactd/libreact dir" stage_uninstall

# ---- plain PREFIX install ------------------------------------------------------

prefix=$tmp/prefix
prefix_install() {
    make -s --no-print-directory B="$B" PREFIX="$prefix" install >"$tmp/install2.log" 2>&1 ||
        { cat "$tmp/install2.log"; return 1; }
    diff <(expect_files "${prefix#/}" | sed "s|^${prefix#/}/||") <(installed_files "$prefix")
}
check "make install PREFIX=TMP installs every file" prefix_install

# The first line is the version, the second the kernels chosen at run time.
versions() {
    [ "$("$prefix/bin/reactgan" --version | head -1)" = "reactgan $version" ] &&
        [ "$("$prefix/bin/reactd" --version | head -1)" = "reactd $version" ] &&
        "$prefix/bin/reactgan" --version | grep -Eqx 'kernels (portable|avx2|avx512)'
}
check "installed reactgan and reactd --version print $version" versions

prefix_embed() {
    local pc="env PKG_CONFIG_PATH=$prefix/lib/pkgconfig $PKG_CONFIG"
    # shellcheck disable=SC2046
    "$CC" -std=c11 -Wall -Wextra -Werror clients/c/embed.c $($pc --cflags --libs libreact) \
        -Wl,-rpath,"$($pc --variable=libdir libreact)" -o "$tmp/embed-prefix" || return 1
    "$tmp/embed-prefix" "$prefix/share/reactd/models/hh8.safetensors" 0 | tail -1 | grep -qx ok
}
check "embed.c against PREFIX's .pc (rpath), runs on hh8" prefix_embed

prefix_uninstall() {
    make -s --no-print-directory B="$B" PREFIX="$prefix" uninstall || return 1
    local left
    left=$(installed_files "$prefix"; cd "$prefix" && find . -type d -name '*react*')
    [ -z "$left" ] || { echo "left behind: $left"; return 1; }
}
check "make uninstall PREFIX=TMP leaves no file, no reactd/libreact dir" prefix_uninstall

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
