package dev.lodestone

import kotlinx.coroutines.channels.awaitClose
import kotlinx.coroutines.channels.trySendBlocking
import kotlinx.coroutines.flow.Flow
import kotlinx.coroutines.flow.buffer
import kotlinx.coroutines.flow.callbackFlow

/**
 * The session's positions as a cold [Flow]: collecting installs the session's listener,
 * cancelling removes it. Positions arrive on the thread that pushed the sensor data; a slow
 * collector sees the latest ones (the buffer keeps 64).
 *
 * Android-free, so it is compiled and tested on the desktop JVM.
 */
fun PositioningSession.positions(): Flow<Position> = callbackFlow {
    setListener(object : PositionListener {
        override fun onPosition(position: Position) {
            trySendBlocking(position)
        }
    })
    awaitClose { setListener(null) }
}.buffer(64)
