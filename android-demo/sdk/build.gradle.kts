// The Lodestone SDK for Android: the Rust library (built here by cargo-ndk for each ABI), its
// uniffi Kotlin bindings (generated into build/, never committed) and the Kotlin layer in
// src/main/kotlin (Android-free parts tested on the desktop JVM by scripts/test-bindings.sh).
import org.gradle.api.tasks.Exec

plugins {
    id("com.android.library")
    id("org.jetbrains.kotlin.android")
}

val repoRoot = rootDir.parentFile
val jniOut = layout.buildDirectory.dir("rustJniLibs")
val bindingsOut = layout.buildDirectory.dir("generated/uniffi")

android {
    namespace = "dev.lodestone"
    compileSdk = 35
    defaultConfig { minSdk = 26 }
    sourceSets["main"].jniLibs.srcDir(jniOut)
    sourceSets["main"].java.srcDir(bindingsOut)
    compileOptions {
        sourceCompatibility = JavaVersion.VERSION_17
        targetCompatibility = JavaVersion.VERSION_17
    }
}

kotlin { jvmToolchain(17) }

dependencies {
    implementation("net.java.dev.jna:jna:5.14.0@aar")
    implementation("org.jetbrains.kotlinx:kotlinx-coroutines-android:1.9.0")
}

// cargo-ndk (`cargo install cargo-ndk`) with ANDROID_NDK_HOME set, as Android Studio does.
val cargoNdk by tasks.registering(Exec::class) {
    workingDir = repoRoot
    commandLine(
        "cargo", "ndk", "-t", "arm64-v8a", "-t", "x86_64", "-o", jniOut.get().asFile.path,
        "build", "--release", "-p", "lodestone-ffi",
    )
}

// Bindings from a host build of the same library (uniffi library mode reads its metadata).
val uniffiBindings by tasks.registering(Exec::class) {
    workingDir = repoRoot
    commandLine(
        "sh", "-c",
        "cargo build --release -p lodestone-ffi && cargo build --profile bindgen -p uniffi-bindgen && " +
            "target/bindgen/uniffi-bindgen generate --library target/release/liblodestone_ffi.so " +
            "--language kotlin --out-dir '${bindingsOut.get().asFile.path}'",
    )
}

tasks.named("preBuild") { dependsOn(cargoNdk, uniffiBindings) }
